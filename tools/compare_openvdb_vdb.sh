#!/usr/bin/env bash
# Transmittance through .vdb files, nonexp against the OpenVDB peer on the same file: each
# file is imported by `nonexp import FILE.vdb --scale S` and marched exactly (`nonexp
# transmittance --exp`, f32), and read by the peer with OpenVDB itself (`peer_march FILE.vdb
# --check`, f64: see ../shared/peers/openvdb/README.md). Segments are random, seeded, with
# endpoints in the file's world box grown by a quarter on each side (rounded to f32 first, so
# both programs read the same numbers). Prints max |T_ours - T_peer| per file and scale.
#
# Usage: tools/compare_openvdb_vdb.sh [FILE.vdb ...]   (default: the fixtures and the cloud)
# Env:   PEER=path/to/peer_march  NONEXP=path/to/nonexp  SEGMENTS=5000
# Needs: the peer built (../shared/peers/openvdb/build.sh target/peer_openvdb/peer_march) and,
# for the cloud, bash tools/make_cloud.sh target/cloud.
set -euo pipefail

PEER=${PEER:-target/peer_openvdb/peer_march}
NONEXP=${NONEXP:-target/release/nonexp}
SEGMENTS=${SEGMENTS:-5000}
FIX=grid/tests/fixtures/vdb
FILES=("$@")
if [[ ${#FILES[@]} -eq 0 ]]; then
  FILES=("$FIX/fog_blosc.vdb" "$FIX/fog_zip.vdb" "$FIX/fog_half.vdb" "$FIX/fog_bg.vdb" "$FIX/tiles.vdb"
         "$FIX/double.vdb" "$FIX/cloud_small.vdb")
  [[ -f target/cloud/cloud.vdb ]] && FILES+=(target/cloud/cloud.vdb)
fi
if [[ ! -x $PEER ]]; then echo "peer binary $PEER not found (see ../shared/peers/openvdb/README.md)" >&2; exit 1; fi
if [[ ! -x $NONEXP ]]; then cargo build --release -p nonexp-cli >&2; fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf '%-28s %6s %10s %12s %14s\n' file scale segments "T<0.999" "max|dT|"
for f in "${FILES[@]}"; do
  for scale in 1 20; do
    "$NONEXP" import "$f" --scale "$scale" -o "$tmp/g.nxg" >"$tmp/report.txt"
    # World box of the imported grid: origin and voxel size from the report, resolution n.
    python3 - "$tmp/report.txt" "$SEGMENTS" >"$tmp/segs.csv" <<'PY'
import random, re, struct, sys
text = open(sys.argv[1]).read()
n = int(re.search(r"resolution\s+(\d+)\^3", text).group(1))
o = [float(v) for v in re.search(r"origin \(([^)]*)\)", text).group(1).split(",")]
h = float(re.search(r"voxel size ([0-9.eE+-]+)", text).group(1))
f32 = lambda v: struct.unpack("f", struct.pack("f", v))[0]
rng = random.Random(7)
edge = n * h
for _ in range(int(sys.argv[2])):
    p = [f32(o[d] - edge / 4 + rng.random() * edge * 1.5) for d in range(3) for _ in (0, 1)]
    print(",".join(repr(p[i]) for i in (0, 2, 4, 1, 3, 5)))
PY
    "$NONEXP" transmittance "$tmp/g.nxg" --exp <"$tmp/segs.csv" >"$tmp/ours.txt"
    "$PEER" "$f" "$tmp/segs.csv" --scale "$scale" --check "$tmp/peer.csv" >/dev/null 2>&1
    paste -d' ' "$tmp/ours.txt" "$tmp/peer.csv" | awk -v f="$(basename "$f")" -v s="$scale" '
      {d = $1 - $2; if (d < 0) d = -d; if (d > m) m = d; if ($2 < 0.999) k++}
      END {printf "%-28s %6s %10d %12d %14.3g\n", f, s, NR, k, m}'
  done
done
