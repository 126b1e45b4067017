#!/usr/bin/env bash
# Builds tools/make_cloud.cpp (g++ -O1, into target/cloud/) and writes the procedural cumulus cloud
# with OpenVDB (FloatGrid "density", fog volume, and FloatGrid "gamma", a transmittance-mode field;
# float32, Blosc, voxel size 1/RES, world [0,1]^3;
# see the comment at the top of make_cloud.cpp):
#   target/cloud/cloud.vdb                       RES 256, about 1.06e6 active voxels (not committed)
#   grid/tests/fixtures/vdb/cloud_small.vdb      RES 64, about 1.7e4 active voxels, ~80 KB (committed)
#   grid/tests/fixtures/vdb/cloud_small.sample.csv  OpenVDB's read-back summary of it: the expect-file
#                                                header plus sum_values/min/max and every 97th voxel
#   target/cloud/cloud512.vdb                    RES 512, only with --large (about 8.5e6 voxels, ~30 MB)
# Usage (from the project root): bash tools/make_cloud.sh [--large] [--seed N]
# Needs libopenvdb-dev (OpenVDB 10.0.1), libtbb-dev, g++. About 20 s to compile, 3 s for RES 256.
set -euo pipefail
cd "$(dirname "$0")/.."
large=0; seed=1
while [[ $# -gt 0 ]]; do
  case $1 in
    --large) large=1 ;;
    --seed) seed=$2; shift ;;
    *) echo "usage: $0 [--large] [--seed N]" >&2; exit 2 ;;
  esac
  shift
done
BIN=target/cloud/make_cloud
mkdir -p target/cloud grid/tests/fixtures/vdb
if [[ ! -x $BIN || tools/make_cloud.cpp -nt $BIN ]]; then
  echo "compiling $BIN"
  g++ -O1 -std=c++17 -Wall -Wextra tools/make_cloud.cpp -o "$BIN" -lopenvdb -lImath -ltbb -lpthread
fi
"$BIN" 256 target/cloud/cloud.vdb --seed "$seed"
"$BIN" 64 grid/tests/fixtures/vdb/cloud_small.vdb --seed "$seed" --sample grid/tests/fixtures/vdb/cloud_small.sample.csv
if [[ $large == 1 ]]; then "$BIN" 512 target/cloud/cloud512.vdb --seed "$seed"; fi
vdb_print -l target/cloud/cloud.vdb | grep -E 'active voxels|Bounding box|Configuration|Root'
