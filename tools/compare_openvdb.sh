#!/usr/bin/env bash
# Side-by-side throughput of our exact DDA (nonexp bench --grid/--segments --exp) and the OpenVDB
# peer (target/peer_openvdb/peer_march, see ../shared/peers/openvdb/README.md) on the same files,
# alternating the two programs round by round so machine noise hits both.
#
# Usage: tools/compare_openvdb.sh [ROUNDS]        (default 3 rounds; run from the project root)
# Env:   PEER=path/to/peer_march  DATA=dir-with-npy-and-csv  NONEXP=path/to/nonexp
#
# Prints, per case, a correctness line (max |T_ours - T_peer| over all segments; ours is f32,
# the peer f64) and the median over rounds of each program's segments/s and voxel steps/s:
#   ours scalar   1 thread, one segment at a time     peer serial   1 thread, plain loop
#   ours packet   1 thread, 8-lane packets             peer parallel 2 threads, tbb::parallel_for
#   ours parallel 2 threads, packets on a rayon pool
#   ours parallel_warm  the same, timed right after an untimed parallel pass (steady state; on
#                 this VM an idle vCPU takes ~1 ms to wake, which dominates passes of ~2 ms)
#   ours nonexp_* the same variants in the NON-exponential model (the peer has none: this is
#                 what the model costs against the standard tool), on the case's sigma_t with a
#                 gamma of its own per voxel (uniform in [0.05, 1), seeded), so runs of equal
#                 gamma do not fuse
# Voxel steps are each program's own count (ours: voxel-level DDA iterations in occupied 8^3
# bricks, empty bricks are crossed in one step; the peer's: voxel DDA iterations inside the
# leaf-granular HDDA spans), so compare segments/s first.
#
# Then, per case, the named keys (medians over rounds, segments/s ratios):
#   exp_vs_openvdb_per_thread      ours exponential packet, 1 thread / peer serial
#   nonexp_vs_openvdb_per_thread   ours non-exponential packet, 1 thread / peer serial
#   exp_vs_openvdb_2_threads       ours exponential parallel / peer parallel (2 threads each)
#   nonexp_vs_openvdb_2_threads    ours non-exponential parallel / peer parallel
# and a second correctness line on far copies of the segments: each start moved 1e6 back along
# its segment (endpoints rounded to f32 first, so both programs read the same numbers).
set -euo pipefail

ROUNDS=${1:-3}
PEER=${PEER:-target/peer_openvdb/peer_march}
DATA=${DATA:-target/peer_openvdb/data}
NONEXP=${NONEXP:-target/release/nonexp}

if [[ ! -x $PEER ]]; then echo "peer binary $PEER not found (see ../shared/peers/openvdb/README.md)" >&2; exit 1; fi
if [[ ! -x $NONEXP ]]; then cargo build --release -p nonexp-cli >&2; fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# name grid segments repeat
CASES=(
  "small24 $DATA/small24.npy $DATA/small24_segs.csv 200"
  "shell128 $DATA/shell128.npy $DATA/shell128_cam_segs.csv 40"
)

median() { sort -g | awk '{v[NR]=$1} END {if (NR==0) print "nan"; else if (NR%2) print v[(NR+1)/2]; else print (v[NR/2]+v[NR/2+1])/2}'; }

echo "nonexp vs OpenVDB peer, exact DDA, exponential T = exp(-sum sigma ds); $ROUNDS alternating rounds"
echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
for c in "${CASES[@]}"; do
  read -r name grid segs repeat <<<"$c"
  [[ -f $grid && -f $segs ]] || { echo "missing $grid or $segs" >&2; exit 1; }
  # Correctness: both programs' T for every segment, as given and moved far away.
  "$NONEXP" transmittance "$grid" --exp <"$segs" >"$tmp/ours_t.txt"
  "$PEER" "$grid" "$segs" --check "$tmp/peer_t.csv" >/dev/null 2>&1
  maxdiff=$(paste -d' ' "$tmp/ours_t.txt" "$tmp/peer_t.csv" | awk '{d=$1-$2; if (d<0) d=-d; if (d>m) m=d} END {printf "%.3g", m}')
  nseg=$(wc -l <"$tmp/ours_t.txt")
  python3 - "$segs" "$tmp/far.csv" "$grid" "$tmp/gamma.npy" <<'PY'
import sys
import numpy as np
s = np.loadtxt(sys.argv[1], delimiter=",", dtype=np.float64).astype(np.float32).astype(np.float64)
d = s[:, 3:] - s[:, :3]
n = np.linalg.norm(d, axis=1, keepdims=True)
far = s.copy()
far[:, :3] = s[:, :3] - 1e6 * d / np.where(n > 0, n, 1)
np.savetxt(sys.argv[2], far.astype(np.float32).astype(np.float64), delimiter=",", fmt="%.17g")
sigma = np.load(sys.argv[3])
gamma = np.random.default_rng(12).uniform(0.05, 1.0, sigma.shape).astype(np.float32)
np.save(sys.argv[4], np.where(sigma > 0, gamma, np.float32(1)))
PY
  "$NONEXP" transmittance "$grid" --exp <"$tmp/far.csv" >"$tmp/ours_far.txt"
  "$PEER" "$grid" "$tmp/far.csv" --check "$tmp/peer_far.csv" >/dev/null 2>&1
  fardiff=$(paste -d' ' "$tmp/ours_far.txt" "$tmp/peer_far.csv" | awk '{d=$1-$2; if (d<0) d=-d; if (d>m) m=d} END {printf "%.3g", m}')
  "$NONEXP" import "$grid" --gamma "$tmp/gamma.npy" -o "$tmp/$name.nxg" >/dev/null
  : >"$tmp/$name.vals"
  for ((r = 1; r <= ROUNDS; r++)); do
    # Alternate which program goes first.
    if ((r % 2)); then order="peer ours"; else order="ours peer"; fi
    for who in $order; do
      if [[ $who == peer ]]; then
        "$PEER" "$grid" "$segs" --bench --repeat "$repeat" --threads 2 2>/dev/null | tee "$tmp/peer_$r.txt" >/dev/null
        awk '/^(serial|parallel) /{
               for (i = 1; i <= NF; i++) { split($i, kv, "="); f[kv[1]] = kv[2] }
               print "peer_" $1, f["threads"], f["segments_per_s"], f["voxel_steps_per_s"] }' "$tmp/peer_$r.txt" >>"$tmp/$name.vals"
        grep '^per_pass' "$tmp/peer_$r.txt" >"$tmp/$name.peer_counts"
      else
        "$NONEXP" bench --grid "$grid" --segments "$segs" --exp --repeat "$repeat" --threads 2 | tee "$tmp/ours_$r.txt" >/dev/null
        awk '/^(scalar|packet|parallel|parallel_warm) /{
               for (i = 1; i <= NF; i++) { split($i, kv, "="); f[kv[1]] = kv[2] }
               print "ours_" $1, f["threads"], f["segments_per_s"], f["voxel_steps_per_s"] }' "$tmp/ours_$r.txt" >>"$tmp/$name.vals"
        grep '^per_pass' "$tmp/ours_$r.txt" >"$tmp/$name.ours_counts"
        "$NONEXP" bench --grid "$tmp/$name.nxg" --segments "$segs" --repeat "$repeat" --threads 2 | tee "$tmp/nonexp_$r.txt" >/dev/null
        awk '/^(scalar|packet|parallel|parallel_warm) /{
               for (i = 1; i <= NF; i++) { split($i, kv, "="); f[kv[1]] = kv[2] }
               print "ours_nonexp_" $1, f["threads"], f["segments_per_s"], f["voxel_steps_per_s"] }' "$tmp/nonexp_$r.txt" >>"$tmp/$name.vals"
      fi
    done
  done
  echo
  echo "== $name: $nseg segments, repeat $repeat passes per round; max |T_ours - T_peer| = $maxdiff"
  echo "   starts moved 1e6 back along each segment: max |T_ours - T_peer| = $fardiff"
  echo "   ours: $(cat "$tmp/$name.ours_counts")"
  echo "   peer: $(cat "$tmp/$name.peer_counts")"
  printf '   %-26s %7s %16s %18s   %s\n' variant threads "segments/s" "voxel steps/s" "(medians over rounds; all rounds' segments/s)"
  for v in ours_scalar ours_packet ours_parallel ours_parallel_warm \
    ours_nonexp_scalar ours_nonexp_packet ours_nonexp_parallel ours_nonexp_parallel_warm peer_serial peer_parallel; do
    th=$(awk -v v="$v" '$1==v {print $2; exit}' "$tmp/$name.vals")
    sps=$(awk -v v="$v" '$1==v {print $3}' "$tmp/$name.vals" | median)
    vps=$(awk -v v="$v" '$1==v {print $4}' "$tmp/$name.vals" | median)
    all=$(awk -v v="$v" '$1==v {printf "%.3g ", $3}' "$tmp/$name.vals")
    printf '   %-26s %7s %16.4g %18.4g   %s\n' "${v/_/ }" "$th" "$sps" "$vps" "$all"
  done
  ours1=$(awk '$1=="ours_packet" {print $3}' "$tmp/$name.vals" | median)
  peer1=$(awk '$1=="peer_serial" {print $3}' "$tmp/$name.vals" | median)
  ours2=$(awk '$1=="ours_parallel" {print $3}' "$tmp/$name.vals" | median)
  peer2=$(awk '$1=="peer_parallel" {print $3}' "$tmp/$name.vals" | median)
  nonexp1=$(awk '$1=="ours_nonexp_packet" {print $3}' "$tmp/$name.vals" | median)
  nonexp2=$(awk '$1=="ours_nonexp_parallel" {print $3}' "$tmp/$name.vals" | median)
  awk -v a="$ours1" -v b="$peer1" -v c="$ours2" -v d="$peer2" -v e="$nonexp1" -v f="$nonexp2" -v n="$name" \
    'BEGIN {
       printf "   %s exp_vs_openvdb_per_thread %.2f\n", n, a/b
       printf "   %s nonexp_vs_openvdb_per_thread %.2f\n", n, e/b
       printf "   %s exp_vs_openvdb_2_threads %.2f\n", n, c/d
       printf "   %s nonexp_vs_openvdb_2_threads %.2f\n", n, f/d }'
done
