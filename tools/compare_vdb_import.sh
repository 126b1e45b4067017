#!/usr/bin/env bash
# Reading a .vdb file, nonexp against OpenVDB, side by side: each round runs `nonexp import
# FILE -o (temp)` (its "openvdb read" line: file read, decode and grid build, in process) and
# OpenVDB's own reader (tools/openvdb_read_time.sh's program: io::File open + readGrid, in
# process), alternating so machine noise hits both; peak resident memory of each process by
# /usr/bin/time. Prints the medians over rounds and their ratio.
#
# Usage: tools/compare_vdb_import.sh [FILE.vdb] [ROUNDS]   (default target/cloud/cloud.vdb, 11)
# Needs: libopenvdb-dev, g++ (the OpenVDB program is built on first use), bash tools/make_cloud.sh target/cloud.
set -euo pipefail
cd "$(dirname "$0")/.."
FILE=${1:-target/cloud/cloud.vdb}
ROUNDS=${2:-11}
NONEXP=${NONEXP:-target/release/nonexp}
OV=target/openvdb_read_time/openvdb_read_time
[[ -x $NONEXP ]] || cargo build --release -p nonexp-cli >&2
[[ -x $OV ]] || bash tools/openvdb_read_time.sh "$FILE" density 1 >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$OV" "$FILE" density >/dev/null   # warm the page cache
for ((r = 0; r < ROUNDS; r++)); do
  /usr/bin/time -f "%M" -o "$tmp/rss" "$NONEXP" import "$FILE" -o "$tmp/g.nxg" >"$tmp/out"
  grep -o 'openvdb read *[0-9.]*' "$tmp/out" | awk '{print $3}' >>"$tmp/ours_ms"
  cat "$tmp/rss" >>"$tmp/ours_kb"
  /usr/bin/time -f "%M" -o "$tmp/rss" "$OV" "$FILE" density >"$tmp/out"
  grep -o 'read_ms=[0-9.]*' "$tmp/out" | cut -d= -f2 >>"$tmp/ov_ms"
  cat "$tmp/rss" >>"$tmp/ov_kb"
done
median() { sort -g "$1" | awk '{v[NR]=$1} END {if (NR%2) print v[(NR+1)/2]; else print (v[NR/2]+v[NR/2+1])/2}'; }
om=$(median "$tmp/ours_ms"); vm=$(median "$tmp/ov_ms"); ok=$(median "$tmp/ours_kb"); vk=$(median "$tmp/ov_kb")
echo "file $FILE, $ROUNDS alternating rounds, load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "nonexp  read_ms_median=$om peak_rss_kb_median=$ok"
echo "openvdb read_ms_median=$vm peak_rss_kb_median=$vk"
awk -v a="$om" -v b="$vm" -v c="$ok" -v d="$vk" 'BEGIN {printf "nonexp/openvdb time %.2fx, peak memory %.2fx\n", a / b, c / d}'
