#!/usr/bin/env bash
# Held-out L1 of the fit defaults against the paper's settings (Adam at learning rate 0.5 for both
# parameters, 512 epochs, batches of 16000), exp and nonexp, on every procedural scene at one
# resolution; the table splits the loss by voxel class too (nonexp fit --help).
#
#   tools/compare_fit_settings.sh [RES] [WORKDIR]        (default 64, a temporary directory)
#
# Env: NONEXP=path/to/nonexp (default target/release/nonexp). Prints a markdown table; the
# summaries stay in WORKDIR/<scene>_<model>_<settings>.json.
set -euo pipefail
RES=${1:-64}
WORK=${2:-$(mktemp -d)}
NONEXP=${NONEXP:-target/release/nonexp}
mkdir -p "$WORK"
[[ -x $NONEXP ]] || cargo build --release -p nonexp-cli >&2
SCENES="plane checkerboards fractal city-building city trees"
for scene in $SCENES; do
  "$NONEXP" scene "$scene" -o "$WORK/$scene.obj" >/dev/null
  "$NONEXP" voxelize "$WORK/$scene.obj" --res "$RES" -o "$WORK/${scene}.nxg" >/dev/null
  for model in exp nonexp; do
    for settings in defaults paper; do
      flags=()
      [[ $settings == paper ]] && flags=(--lr-depth 0.5 --lr-gamma 0.5 --epochs 512 --batch 16000)
      echo "$scene $model $settings" >&2
      "$NONEXP" fit "$WORK/$scene.nxg" "$WORK/$scene.obj" --model "$model" "${flags[@]}" \
        -o "$WORK/${scene}_${model}_${settings}.nxg" \
        --summary "$WORK/${scene}_${model}_${settings}.json" >/dev/null 2>&1
    done
  done
done
python3 - "$WORK" $SCENES <<'PY'
import json, sys
work, scenes = sys.argv[1], sys.argv[2:]
def load(s, m, k):
    return json.load(open(f"{work}/{s}_{m}_{k}.json"))
print("| scene | settings | exp L1 | nonexp L1 | nonexp lower by | one_normal | mixed_normals | aggregate | nonexp fit s |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
for s in scenes:
    for k in ("defaults", "paper"):
        e, n = load(s, "exp", k), load(s, "nonexp", k)
        cells = []
        for c in ("one_normal", "mixed_normals", "aggregate"):
            ce, cn = e["heldout_by_class"][c], n["heldout_by_class"][c]
            if ce["heldout_l1"] is None:
                cells.append("-")
            else:
                cells.append(f"{100 * (1 - cn['heldout_l1'] / ce['heldout_l1']):.1f}%")
        lower = 100 * (1 - n["heldout_l1"] / e["heldout_l1"])
        print(f"| {s} | {k} | {e['heldout_l1']:.4f} | {n['heldout_l1']:.4f} | {lower:.1f}% | "
              + " | ".join(cells) + f" | {n['wall_s']:.0f} |")
PY
