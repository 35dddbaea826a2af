#!/usr/bin/env bash
# The main job on a fresh machine, a small but real end-to-end run (~15 min on 2 idle cores):
# set up; generate a small vigor-like dataset (300 samples) and verify it; export it in VIGOR's
# layout; write preview images; train CROSS briefly with the CPU config (full supervision);
# evaluate it (coarse-to-fine and exhaustive, known and unknown orientation) on test_same; write
# the HTML report. Outputs go to out/ (override with OUT=...). Rerunning resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
OUT=${OUT:-out}
LIMIT=${LIMIT:-300}
WORKERS=${WORKERS:-2}
STEPS=${STEPS:-600}
DS="$OUT/vigor-like"
RUN="$OUT/runs/vigor-full"
mkdir -p "$OUT/runs"

resume=""; [ -e "$DS/.simworld-writing.json" ] || [ -e "$DS/dataset.json" ] && resume="--resume"
simworld generate scenarios/vigor-like.yaml --out "$DS" --limit "$LIMIT" --workers "$WORKERS" $resume
simworld verify "$DS"
rm -rf "$OUT/vigor-export" && simworld export vigor "$DS" --out "$OUT/vigor-export"
simworld preview scenarios/vigor-like.yaml --out "$OUT/preview" --samples 4

resume=""; [ -e "$RUN/latest.pt" ] && resume="--resume"
cross train scenarios/train/vigor-full.yaml --data "$DS" --out "$RUN" --max-steps "$STEPS" $resume
cross eval "$RUN" --data "$DS" --split test_same
cross report "$RUN" --out "$OUT/report.html"
echo "done: dataset $DS, VIGOR layout $OUT/vigor-export, previews $OUT/preview,"
echo "      run $RUN (metrics-test_same.json), report $OUT/report.html"
