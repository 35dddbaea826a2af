#!/usr/bin/env bash
# The main job on a fresh machine: set up, generate a small vigor-like dataset, verify it,
# export it in VIGOR's layout, and write preview images. Outputs go to out/ (override: OUT=...).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
OUT=${OUT:-out}
LIMIT=${LIMIT:-200}
WORKERS=${WORKERS:-2}
mkdir -p "$OUT"
simworld generate scenarios/vigor-like.yaml --out "$OUT/vigor-like" --limit "$LIMIT" \
  --workers "$WORKERS" $( [ -f "$OUT/vigor-like/.simworld-writing.json" ] || [ -f "$OUT/vigor-like/dataset.json" ] && echo --resume )
simworld verify "$OUT/vigor-like"
rm -rf "$OUT/vigor-export" && simworld export vigor "$OUT/vigor-like" --out "$OUT/vigor-export"
simworld preview scenarios/vigor-like.yaml --out "$OUT/preview" --samples 4
echo "done: dataset $OUT/vigor-like, VIGOR layout $OUT/vigor-export, previews $OUT/preview"
