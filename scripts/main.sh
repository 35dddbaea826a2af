#!/usr/bin/env bash
# The main job on a fresh machine, a small but real end-to-end run (15–23 min on 2 idle cores):
# set up; generate a vigor-like dataset (LIMIT samples, towns of seed SEED) and verify it;
# export it in VIGOR's layout; write preview images; train CROSS with the CPU recipe (full
# supervision, scenarios/train/vigor-full.yaml, its 1000 steps); evaluate it on the first
# EVAL_SAMPLES samples of test_same and test_cross (known and unknown orientation, coarse-to-
# fine search; the exhaustive comparison is benchmarks/inference.py and the efficiency
# experiment); write the HTML report. Outputs go to OUT.
# Rerunning resumes.
#   SEED=7 OUT=/tmp/seed7 bash scripts/main.sh     # the same job on towns of another seed
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
OUT=${OUT:-out}
SEED=${SEED:-0}
LIMIT=${LIMIT:-800}
WORKERS=${WORKERS:-2}
EVAL_SAMPLES=${EVAL_SAMPLES:-100}
DS="$OUT/vigor-like"
RUN="$OUT/runs/vigor-full"
mkdir -p "$OUT/runs"
t0=$(date +%s)
stamp() { echo "[main] $1 done at $(( $(date +%s) - t0 )) s"; }

resume=""; [ -e "$DS/.simworld-writing.json" ] || [ -e "$DS/dataset.json" ] && resume="--resume"
simworld generate scenarios/vigor-like.yaml --out "$DS" --limit "$LIMIT" --seed "$SEED" \
    --workers "$WORKERS" $resume
simworld verify "$DS"
stamp generate
rm -rf "$OUT/vigor-export" && simworld export vigor "$DS" --out "$OUT/vigor-export" --workers "$WORKERS"
simworld preview scenarios/vigor-like.yaml --out "$OUT/preview" --samples 4 --seed "$SEED"
stamp "export + preview"

resume=""; [ -e "$RUN/latest.pt" ] && resume="--resume"
cross train scenarios/train/vigor-full.yaml --data "$DS" --out "$RUN" $resume
stamp train
cross eval "$RUN" --data "$DS" --split test_same --max-samples "$EVAL_SAMPLES" --search c2f
cross eval "$RUN" --data "$DS" --split test_cross --max-samples "$EVAL_SAMPLES" --search c2f
stamp eval
cross report "$RUN" --out "$OUT/report.html"
stamp report
echo "done: dataset $DS, VIGOR layout $OUT/vigor-export, previews $OUT/preview,"
echo "      run $RUN (metrics-test_same.json, metrics-test_cross.json),"
echo "      report $OUT/report.html"
