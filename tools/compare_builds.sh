#!/usr/bin/env bash
# Do two builds of nonexp give the same bytes? Runs the same scenes, voxelizations, fits (exp
# and nonexp, exact DDA and --march, SGGX and --isotropic) and transmittance queries with each
# binary and compares every output file bit for bit. For refactors that must not change results.
#
#   tools/compare_builds.sh OLD/nonexp NEW/nonexp [WORKDIR]
#
# Exit status 0 when every file is identical, 1 otherwise (the differing files are listed).
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 OLD_NONEXP NEW_NONEXP [WORKDIR]" >&2
    exit 2
fi
old=$1 new=$2
work=${3:-$(mktemp -d)}
mkdir -p "$work"

# Segments through the unit cube and beyond, the same for both builds.
python3 - "$work/segments.csv" <<'PY'
import random, sys
r = random.Random(5)
with open(sys.argv[1], "w") as f:
    for _ in range(3000):
        f.write(",".join("%.6f" % r.uniform(-0.7, 0.7) for _ in range(6)) + "\n")
PY

run() {
    local bin=$1 out=$2
    mkdir -p "$out"
    for s in city-building checkerboards; do
        "$bin" scene "$s" -o "$out/$s.obj" > /dev/null
        "$bin" voxelize "$out/$s.obj" --res 24 -o "$out/${s}24.nxg" > /dev/null
        "$bin" voxelize "$out/$s.obj" --res 16 --isotropic -o "$out/${s}16i.nxg" > /dev/null
        for m in exp nonexp; do
            "$bin" fit "$out/${s}24.nxg" "$out/$s.obj" --model $m --epochs 16 \
                -o "$out/${s}24_$m.nxg" --log "$out/${s}24_$m.csv" > /dev/null 2>&1
            "$bin" fit "$out/${s}16i.nxg" "$out/$s.obj" --model $m --epochs 16 --march 0.5 \
                -o "$out/${s}16i_$m.nxg" > /dev/null 2>&1
        done
    done
    "$bin" scene trees -o "$out/trees.obj" --seed 3 > /dev/null
    "$bin" voxelize "$out/trees.obj" --res 16 -o "$out/trees16.nxg" > /dev/null
    "$bin" fit "$out/trees16.nxg" "$out/trees.obj" --model nonexp --epochs 8 -o "$out/trees16_nonexp.nxg" > /dev/null 2>&1
    for g in city-building24_nonexp city-building16i_nonexp checkerboards24_nonexp trees16_nonexp; do
        for opts in "" "--exp" "--march 0.5" "--march 0.5 --exp"; do
            # shellcheck disable=SC2086
            "$bin" transmittance "$out/$g.nxg" $opts < "$work/segments.csv" \
                > "$out/T_${g}_$(echo "$opts" | tr -d ' -.').txt"
        done
    done
}

run "$old" "$work/old"
run "$new" "$work/new"
status=0
count=0
for f in "$work/old"/*; do
    name=$(basename "$f")
    count=$((count + 1))
    if ! cmp -s "$f" "$work/new/$name"; then
        echo "differs: $name"
        status=1
    fi
done
echo "$count files compared in $work: $([ $status = 0 ] && echo 'all identical' || echo 'some differ')"
exit $status
