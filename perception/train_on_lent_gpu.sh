#!/usr/bin/env bash
# One call of the workplace's `device` tool: make the dataset, train a grasp network (MODEL, CE-GR-NET by default)
# for as many steps as the time budget allows, evaluate it, and leave the results in $OUT (at most 8 files come
# back from there).
#
#   bash perception/train_on_lent_gpu.sh                     # on the lent machine (see the README)
#   DEVICE=cpu DATA=data/cell_tune BUDGET_S=300 OUT=/tmp/out bash perception/train_on_lent_gpu.sh  # dry run
#
# Settings (environment): MODEL (cegrnet; or grconvnet, cegrnet_noexchange), DEVICE (cuda), SCENES (2000),
# DATA_SEED (0), DATA (made when it holds no dataset_card.json), SEED (0), BUDGET_S (540: the whole script,
# inside the tool's 600 s per command),
# WORKERS (cores - 1), SPARSITY (2e-4, CEN's L1 weight; the shipped 2e-3 exchanges every channel, see
# docs/grasp_networks_history.md), LABEL_OVERLAP (later; or narrowest, see perception.grasp_maps), ANGLE_TARGET (owner; or nearest,
# see perception.losses), HARD_QUALITY_WEIGHT (0, off; the shipped weights' last stage used 1.0),
# UNGRASPABLE_WEIGHT (0, off; the shipped weights' last stage used 8.0; cell datasets), TOP1_WEIGHT (0, off; the
# shipped weights' last stage used 0.1; the top-1 term of perception.losses, at its default temperature),
# ANGLE_BACKGROUND_WEIGHT and WIDTH_BACKGROUND_WEIGHT (1, Eq. 9; 0: those terms on labelled pixels only,
# see perception.losses),
# INIT (none; a weights file to start from, e.g. perception/weights/cegrnet.pt),
# LR (1e-3; lower it with INIT), OUT ($OUT). Python
# packages missing there (mujoco, trimesh, ...) travel as wheels in WHEELS (.whl/, see the device tool's
# README); they are installed into /tmp/site first. A second call made at once, while the machine is still
# warm, finds the dataset and continues the run (--resume, one more cosine stage). Each step prints the
# seconds since the start; the log is OUT/log.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
start_s=$SECONDS
OUT=${OUT:?set OUT to the folder the results go to}
MODEL=${MODEL:-cegrnet}
DEVICE=${DEVICE:-cuda}
SCENES=${SCENES:-2000}
DATA_SEED=${DATA_SEED:-0}
SEED=${SEED:-0}
BUDGET_S=${BUDGET_S:-540}
WORKERS=${WORKERS:-$(( $(nproc) > 1 ? $(nproc) - 1 : 1 ))}
SPARSITY=${SPARSITY:-2e-4}
LABEL_OVERLAP=${LABEL_OVERLAP:-later}
ANGLE_TARGET=${ANGLE_TARGET:-owner}
HARD_QUALITY_WEIGHT=${HARD_QUALITY_WEIGHT:-0}
UNGRASPABLE_WEIGHT=${UNGRASPABLE_WEIGHT:-0}
TOP1_WEIGHT=${TOP1_WEIGHT:-0}
ANGLE_BACKGROUND_WEIGHT=${ANGLE_BACKGROUND_WEIGHT:-1}
WIDTH_BACKGROUND_WEIGHT=${WIDTH_BACKGROUND_WEIGHT:-1}
INIT=${INIT:-}
LR=${LR:-1e-3}
DATA=${DATA:-/tmp/cell_gpu_${SCENES}_${DATA_SEED}}
RUN=${RUN:-/tmp/run_${MODEL}_gpu}
PYTHON=${PYTHON:-python3}
export MUJOCO_GL=${MUJOCO_GL:-egl} PYTHONUNBUFFERED=1
mkdir -p "$OUT"
exec > >(tee -a "$OUT/log.txt") 2>&1

say() { echo "[$(( SECONDS - start_s )) s] $*"; }

WHEELS=${WHEELS:-.whl}
if compgen -G "$WHEELS/*.whl" >/dev/null; then
  "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "$WHEELS"/*.whl
  export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH}
fi
export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
say "python $("$PYTHON" -c 'import sys, torch, mujoco; print(sys.version.split()[0], "torch", torch.__version__, "mujoco", mujoco.__version__, "cuda", torch.cuda.is_available())')"

if [ ! -f "$DATA/dataset_card.json" ]; then
  "$PYTHON" -m perception.make_dataset --out "$DATA" --scenes "$SCENES" --seed "$DATA_SEED" --workers "$(nproc)" --no-progress
fi
say "dataset $DATA ready"

if (( BUDGET_S - (SECONDS - start_s) < 180 )); then
  say "less than 180 s of the budget left after the dataset: no training (a call made while the machine is still warm finds the dataset)"
  exit 0
fi
"$PYTHON" -m perception.benchmark_training --data "$DATA" --device "$DEVICE" --workers "$WORKERS" \
  --items 16 --repeats 5 --json "$OUT/benchmark_training.json"
# Steps that fit: what is left of the budget, less a reserve for reading the data, validation and the
# evaluation, at the slower of the measured step and the loaders' rate (with a margin for shared cores).
steps=$("$PYTHON" - "$OUT/benchmark_training.json" "$(( BUDGET_S - (SECONDS - start_s) ))" "$WORKERS" <<'EOF'
import json, sys
bench, left_s, workers = json.load(open(sys.argv[1])), float(sys.argv[2]), int(sys.argv[3])
step_s = min(p["s_median"] for p in bench["precisions"].values())
loader_s = bench["batch_size"] * bench["loader"]["ms_mean"] / 1e3 / workers
train_s = 0.75 * left_s - 60.0
print(max(1, int(train_s / (1.3 * max(step_s, loader_s)))))
EOF
)
val_every=$(( steps / 8 > 0 ? steps / 8 : 1 ))
# A call made while the machine is still warm finds the dataset and the run, and continues the run.
resume=(); done_steps=0
if [ -n "$INIT" ]; then resume=(--init "$INIT"); fi  # a new run only: --resume takes its weights from last.pt
if [ -f "$RUN/last.pt" ]; then
  done_steps=$("$PYTHON" -c 'import sys, torch; print(torch.load(sys.argv[1], map_location="cpu", weights_only=True)["state"]["step"])' "$RUN/last.pt")
  resume=(--resume)
fi
say "training $steps steps from step $done_steps (validation every $val_every)"

# The timeout keeps the evaluation and the copies inside the budget; checkpoints are written at each validation.
timeout --signal=INT $(( BUDGET_S - (SECONDS - start_s) - 45 )) \
  "$PYTHON" -m perception.train --model "$MODEL" --data "$DATA" --out "$RUN" --steps "$(( done_steps + steps ))" --seed "$SEED" --lr "$LR" "${resume[@]}" \
    --device "$DEVICE" --workers "$WORKERS" --cosine-decay --val-every "$val_every" --background-weight 0.02 \
    --sparsity "$SPARSITY" --label-overlap "$LABEL_OVERLAP" --angle-target "$ANGLE_TARGET" --hard-quality-weight "$HARD_QUALITY_WEIGHT" \
    --ungraspable-weight "$UNGRASPABLE_WEIGHT" --top1-weight "$TOP1_WEIGHT" \
    --angle-background-weight "$ANGLE_BACKGROUND_WEIGHT" --width-background-weight "$WIDTH_BACKGROUND_WEIGHT" --quiet || say "training stopped early (exit $?)"
say "training done"

cp "$RUN/best.pt" "$OUT/$MODEL.pt"
cp "$RUN/metrics.json" "$RUN/training_curves.png" "$RUN/MODEL_CARD.md" "$OUT/" 2>/dev/null || true
for split in image object; do
  "$PYTHON" -m perception.evaluate --weights "$RUN/best.pt" --data "$DATA" --split "$split" --quiet \
    --timing-images 5 --json "$OUT/evaluate_$split.json" || say "evaluate --split $split failed (exit $?)"
done
say "results in $OUT: $(ls "$OUT" | tr '\n' ' ')"
