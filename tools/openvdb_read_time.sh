#!/usr/bin/env bash
# OpenVDB's own read time and peak memory for one grid of a .vdb file, to set beside
# `nonexp import` on the same file. Builds tools/openvdb_read_time.cpp (g++ -O2, into
# target/openvdb_read_time/) if needed, reads FILE once untimed (warms the page cache, so
# every timed run reads from memory, not disk), then runs REPEATS fresh processes, each
# timing io::File open(false) (no delayed loading) + readGrid(GRID) + close once.
#
# Usage (from the project root):  bash tools/openvdb_read_time.sh FILE GRID REPEATS
#   e.g. bash tools/openvdb_read_time.sh target/cloud/cloud.vdb density 11
# Prints first:   openvdb_read_ms_median=<median over runs> peak_rss_kb=<median over runs of
#                 the process's ru_maxrss: library + file buffers + grid>
# then the min/max, the RSS before the read (library only), and the grid's counts.
# Needs libopenvdb-dev (OpenVDB 10.0.1), libtbb-dev, g++.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ $# -ne 3 ]]; then echo "usage: $0 FILE GRID REPEATS" >&2; exit 2; fi
FILE=$1; GRID=$2; R=$3
BIN=target/openvdb_read_time/openvdb_read_time
mkdir -p "$(dirname "$BIN")"
if [[ ! -x $BIN || tools/openvdb_read_time.cpp -nt $BIN ]]; then
  echo "compiling $BIN" >&2
  g++ -O2 -std=c++17 -Wall -Wextra tools/openvdb_read_time.cpp -o "$BIN" -lopenvdb -lImath -ltbb -lpthread
fi
"$BIN" "$FILE" "$GRID" >/dev/null   # warm-up, untimed
out=$(for ((r = 0; r < R; r++)); do "$BIN" "$FILE" "$GRID"; done)
key() { grep -o "$1=[^ ]*" <<<"$out" | cut -d= -f2; }
median() { sort -g | awk '{v[NR]=$1} END {if (NR%2) print v[(NR+1)/2]; else print (v[NR/2]+v[NR/2+1])/2}'; }
ms_med=$(key read_ms | median)
rss_med=$(key peak_rss_kb | median)
echo "openvdb_read_ms_median=$ms_med peak_rss_kb=$rss_med"
echo "runs=$R fresh_processes=1 cache=warm min_ms=$(key read_ms | sort -g | head -1) max_ms=$(key read_ms | sort -g | tail -1)" \
     "peak_rss_kb_max=$(key peak_rss_kb | sort -g | tail -1) rss_before_read_kb=$(key rss_before_kb | median)"
last=$(tail -1 <<<"$out")
echo "file=$FILE grid=$GRID $(grep -o 'active_voxels=[^ ]* leaves=[^ ]* mem_bytes=[^ ]* file_bytes=[^ ]* openvdb=[^ ]*' <<<"$last")"
