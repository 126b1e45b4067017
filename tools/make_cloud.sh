#!/usr/bin/env bash
# Builds tools/make_cloud.cpp (g++ -O1, into target/cloud/) and writes the procedural cumulus cloud
# with OpenVDB (FloatGrid "density", fog volume, and FloatGrid "gamma", a transmittance-mode field;
# float32, Blosc, voxel size 1/RES, world [0,1]^3; see the comment at the top of make_cloud.cpp)
# into OUT_DIR:
#   OUT_DIR/cloud.vdb                RES 256, about 1.06e6 active voxels
#   OUT_DIR/cloud_small.vdb          RES 64, about 1.7e4 active voxels, ~80 KB
#   OUT_DIR/cloud_small.sample.csv   OpenVDB's read-back summary of it: the expect-file header
#                                    plus sum_values/min/max and every 97th voxel
#   OUT_DIR/cloud512.vdb             RES 512, only with --large (about 8.5e6 voxels, ~30 MB)
# The committed fixture grid/tests/fixtures/vdb/cloud_small.vdb (and its .sample.csv) came from
# this tool with --seed 1. The tool never writes there, so that a run cannot silently change what
# the tests compare against: to refresh the fixture, write to a scratch folder, compare, and copy
# the two files by hand.
# Needs libopenvdb-dev (OpenVDB 10.0.1, which brings libtbb-dev, Imath and Blosc), libboost-dev
# (which OpenVDB's headers include but the package does not bring) and g++; checked before anything
# is built (vdb_print, from libopenvdb-tools, summarises cloud.vdb when present). About 20 s to compile, 3 s for RES 256.
# OPENVDB_INCLUDE_DIR and OPENVDB_LIB_DIR point the checks and the build at another OpenVDB
# (default: the compiler's own search paths, /usr/include); CXX names the compiler (default g++).
set -euo pipefail

usage() {
  cat <<EOF
usage: $0 [--large] [--seed N] [--force] OUT_DIR

Writes cloud.vdb (256^3), cloud_small.vdb (64^3) and cloud_small.sample.csv into OUT_DIR
(created if missing), and cloud512.vdb (512^3) with --large. Existing files are kept unless
--force; files tracked by git and the repository's test fixtures (grid/tests/fixtures/) are
never written. Needs g++ and OpenVDB: apt-get install libopenvdb-dev libboost-dev g++
EOF
}

large=0; seed=1; force=0; out=""
while [[ $# -gt 0 ]]; do
  case $1 in
    -h|--help) usage; exit 0 ;;
    --large) large=1 ;;
    --force) force=1 ;;
    --seed)
      [[ $# -ge 2 && $2 =~ ^[0-9]+$ ]] || { echo "make_cloud.sh: --seed needs a non-negative integer" >&2; exit 2; }
      seed=$2; shift ;;
    -*) echo "make_cloud.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
    *)
      [[ -z $out ]] || { echo "make_cloud.sh: one OUT_DIR only (got '$out' and '$1')" >&2; exit 2; }
      out=$1 ;;
  esac
  shift
done
[[ -n $out ]] || { echo "make_cloud.sh: missing OUT_DIR" >&2; usage >&2; exit 2; }

root=$(realpath "$(dirname "$0")/..")
fixtures=$root/grid/tests/fixtures
out_abs=$(realpath -m -- "$out")
if [[ -e $out_abs && ! -d $out_abs ]]; then
  echo "make_cloud.sh: OUT_DIR '$out' exists and is not a directory" >&2; exit 2
fi

# Refuses before building anything, so that a wrong folder costs nothing.
names=(cloud.vdb cloud_small.vdb cloud_small.sample.csv)
[[ $large == 1 ]] && names+=(cloud512.vdb)
refused=0
for name in "${names[@]}"; do
  path=$(realpath -m -- "$out_abs/$name")
  if [[ $path == "$fixtures" || $path == "$fixtures"/* ]]; then
    echo "make_cloud.sh: refusing to write $path: it is inside the repository's test fixtures ($fixtures); choose another OUT_DIR" >&2
    refused=1
  elif [[ $path == "$root"/* ]] && git -C "$root" ls-files --error-unmatch -- "${path#"$root"/}" >/dev/null 2>&1; then
    echo "make_cloud.sh: refusing to write $path: it is tracked by git" >&2
    refused=1
  elif [[ -e $path && $force == 0 ]]; then
    echo "make_cloud.sh: $path exists; pass --force to replace it" >&2
    refused=1
  fi
done
[[ $refused == 0 ]] || exit 1

CXX=${CXX:-g++}
include_dir=${OPENVDB_INCLUDE_DIR:-/usr/include}
missing=()
if ! command -v "$CXX" >/dev/null 2>&1; then
  missing+=("the C++ compiler '$CXX' (not on PATH)")
elif [[ -n ${OPENVDB_LIB_DIR:-} ]]; then
  [[ -e $OPENVDB_LIB_DIR/libopenvdb.so ]] || missing+=("the OpenVDB library ($OPENVDB_LIB_DIR/libopenvdb.so)")
elif [[ $("$CXX" -print-file-name=libopenvdb.so) != /* ]]; then
  missing+=("the OpenVDB library (libopenvdb.so, not found by $CXX)")
fi
if [[ ! -f $include_dir/openvdb/openvdb.h ]]; then
  missing+=("the OpenVDB headers ($include_dir/openvdb/openvdb.h)")
elif command -v "$CXX" >/dev/null 2>&1 &&
  ! probe=$("$CXX" -std=c++17 -fsyntax-only ${OPENVDB_INCLUDE_DIR:+-I"$OPENVDB_INCLUDE_DIR"} -x c++ - \
    <<<'#include <openvdb/openvdb.h>' 2>&1); then
  missing+=("a header that openvdb.h includes: $(grep -m1 'fatal error' <<<"$probe" || echo "$CXX failed")")
fi
if [[ ${#missing[@]} -gt 0 ]]; then
  echo "make_cloud.sh: missing:" >&2
  printf '  %s\n' "${missing[@]}" >&2
  echo "install them with: apt-get install libopenvdb-dev libboost-dev g++" >&2
  exit 1
fi

BIN=$root/target/cloud/make_cloud
mkdir -p "$root/target/cloud" "$out_abs"
if [[ ! -x $BIN || $root/tools/make_cloud.cpp -nt $BIN ]]; then
  echo "compiling $BIN"
  "$CXX" -O1 -std=c++17 -Wall -Wextra ${OPENVDB_INCLUDE_DIR:+-I"$OPENVDB_INCLUDE_DIR"} ${OPENVDB_LIB_DIR:+-L"$OPENVDB_LIB_DIR"} \
    "$root/tools/make_cloud.cpp" -o "$BIN" -lopenvdb -lImath -ltbb -lpthread
fi
"$BIN" 256 "$out_abs/cloud.vdb" --seed "$seed"
"$BIN" 64 "$out_abs/cloud_small.vdb" --seed "$seed" --sample "$out_abs/cloud_small.sample.csv"
if [[ $large == 1 ]]; then "$BIN" 512 "$out_abs/cloud512.vdb" --seed "$seed"; fi
if command -v vdb_print >/dev/null 2>&1; then
  vdb_print -l "$out_abs/cloud.vdb" | grep -E 'active voxels|Bounding box|Configuration|Root'
fi
