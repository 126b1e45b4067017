#!/usr/bin/env bash
# Writes the OpenVDB test files in grid/tests/fixtures/vdb/ with OpenVDB's own writer, plus a
# golden dump of each valid grid made by reading the file back with OpenVDB (never by our code).
# Compiles tools/vdb_fixtures.cpp (g++ -O1) into target/vdb_fixtures/, runs it, then checks every
# file with `vdb_print -l -m` (log: target/vdb_fixtures/vdb_print.txt) and lists the sizes.
#
# Usage (from the project root):  bash tools/make_vdb_fixtures.sh [OUT_DIR]
#                                 (default OUT_DIR grid/tests/fixtures/vdb)
# Needs (Debian 12): libopenvdb-dev (OpenVDB 10.0.1) libtbb-dev libblosc-dev libboost-dev g++,
# the tool vdb_print (libopenvdb-tools), optionally python3-openvdb (tile levels of tiles.vdb).
# The output is deterministic except the 36-character UUID OpenVDB writes into every file header.
# Compiling takes about 50 s (one g++ process); running it well under a second.
#
# Expect-CSV format (NAME.expect.csv for a file with one grid, NAME.GRID.expect.csv otherwise):
#   A header of "# key=value" lines:
#     source=FILE (...)            the .vdb it was read back from
#     grid=NAME                    grid name
#     class=fog volume|level set|unknown   GridBase::gridClassToString
#     value_type=float|double      save_float_as_half=0|1
#     file_compression=blosc+active_mask|zip+active_mask|active_mask|none   (what io::File was given)
#     map_type=UniformScaleTranslateMap   transform().mapType()
#     voxel_size=%.17g             voxelSize()[0]  (0.05 -> 0.050000000000000003)
#     translation=x,y,z            %.17g, the map's translation
#     index_to_world_000=x,y,z     %.17g, transform().indexToWorld(Coord(0,0,0)) (world centre of voxel 0,0,0)
#     active_voxel_count=N         activeVoxelCount(), tiles included
#     index_bbox=imin,jmin,kmin,imax,jmax,kmax   evalActiveVoxelBoundingBox, inclusive
#     background=v                 %.9g (%.17g for double)
#     leaf_count=N  leaf_voxel_lines=N  tile_lines=N
#     leaf_inactive_cases=C:n;...  per leaf, the inactive-value encoding OpenVDB's writer picks when
#                                  COMPRESS_ACTIVE_MASK is on (io::MaskCompress metadata 0..6:
#                                  0 none/+bg, 1 all -bg, 2 one other value, 3 mask -bg/+bg,
#                                  4 mask bg/one value, 5 mask two values, 6 all values written);
#                                  files written without the mask flag store every leaf as case 6
#   then one line per ACTIVE TILE (never expanded), sorted by (x0,y0,z0):
#     tile,x0,y0,z0,dim,value      covers voxels [x0,x0+dim) x [y0,y0+dim) x [z0,z0+dim);
#                                  dim 8: tile in a lower internal node, 128: in an upper internal
#                                  node, 4096: at the root (only tiles.vdb has tiles)
#   then one line per ACTIVE LEAF VOXEL, sorted by (i,j,k) (i first):
#     i,j,k,value                  value %.9g for float (round-trips float32), %.17g for double
#   Inactive voxels are never listed (several fixtures store nonzero values in them).
#   active_voxel_count = leaf_voxel_lines + sum over tile lines of dim^3.
# gamma.pairs.expect.csv: i,j,k,density,gamma,gamma_active for every active density voxel, gamma
# being OpenVDB's gamma accessor getValue there (background 1 where gamma is inactive).
# Bad inputs have NAME.why.txt (one line: what OpenVDB was asked to put in the file) and no expect.
#
# Voxel (i,j,k) is centred at world transform(i,j,k) and covers index [i-0.5,i+0.5) per axis.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-grid/tests/fixtures/vdb}
BIN=target/vdb_fixtures/vdb_fixtures
mkdir -p "$OUT" "$(dirname "$BIN")"
if [[ ! -x $BIN || tools/vdb_fixtures.cpp -nt $BIN ]]; then
  echo "compiling $BIN"
  g++ -O1 -std=c++17 -Wall -Wextra tools/vdb_fixtures.cpp -o "$BIN" -lopenvdb -lImath -ltbb -lpthread
fi
"$BIN" "$OUT"

log=target/vdb_fixtures/vdb_print.txt
: >"$log"
fail=0
for f in "$OUT"/*.vdb; do
  if ! vdb_print -l -m "$f" >>"$log" 2>&1; then
    # empty.vdb is valid; vdb_print reports no error for it either
    echo "vdb_print failed on $f" >&2; fail=1
  fi
  echo >>"$log"
done
echo "vdb_print -l -m: all $(ls "$OUT"/*.vdb | wc -l) files read (log $log)"
echo "tiles.vdb: $(vdb_print -l "$OUT/tiles.vdb" | grep -E 'Configuration|Root\(|active tiles' | tr -s ' ' | tr '\n' ';')"
if /usr/bin/python3 -c 'import pyopenvdb' 2>/dev/null; then
  /usr/bin/python3 - "$OUT/tiles.vdb" <<'EOF'
import sys, collections, pyopenvdb as vdb
g = vdb.read(sys.argv[1], 'density')
c = collections.Counter((it.depth, it.count) for it in g.citerOnValues() if it.count > 1)
names = {0: 'root', 1: 'upper internal node (32^3 of 128^3)', 2: 'lower internal node (16^3 of 8^3)'}
for (d, n), k in sorted(c.items()):
    print(f"  tiles.vdb: {k} active tile(s) of {n} voxels at depth {d} = {names.get(d, d)}")
EOF
fi
ls -l "$OUT" | awk 'NR>1 {printf "%9d  %s\n", $5, $9}'
echo "total bytes: $(cat "$OUT"/* | wc -c)"
exit $fail
