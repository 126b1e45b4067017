#!/usr/bin/env bash
# What NanoVDB reads from .nvdb files (nonexp export --nanovdb), as text: per grid its name,
# type, voxel count, placement, boxes, whether NanoVDB's own statistics and checksum give the
# same bytes, and every active voxel (see tools/nvdb_dump.cpp for the format).
#
#   tools/nvdb_dump.sh FILE.nvdb...
#
# Compiles tools/nvdb_dump.cpp once (again when it changes) into $CARGO_TARGET_DIR or target/.
# Needs g++ and the NanoVDB headers: apt-get install libnanovdb-dev g++
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: $0 FILE.nvdb..." >&2
    exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
src=$here/nvdb_dump.cpp
out=${CARGO_TARGET_DIR:-$here/../target}/nvdb_dump
if [ ! -f /usr/include/nanovdb/util/IO.h ] || ! command -v g++ >/dev/null; then
    echo "$0: needs g++ and the NanoVDB headers (apt-get install libnanovdb-dev g++)" >&2
    exit 2
fi
if [ ! -x "$out" ] || [ "$src" -nt "$out" ]; then
    mkdir -p "$(dirname "$out")"
    g++ -O1 -std=c++17 -I/usr/include -o "$out" "$src"
fi
exec "$out" "$@"
