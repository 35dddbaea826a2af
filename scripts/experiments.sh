#!/usr/bin/env bash
# Every paper analysis / ablation / sweep experiment, one after another on this machine, then
# docs/results.md (docs/experiments.md: about a day on 2 idle CPU cores). The experiments share
# one dataset folder (a dataset is generated once for all experiments that use it). Rerunning
# resumes: finished runs are skipped, a killed run continues from its latest checkpoint.
# EXPERIMENTS="semantics structure" picks a subset; OUT (default exp) is the output root.
set -euo pipefail
cd "$(dirname "$0")/.."
. .venv/bin/activate
OUT=${OUT:-exp}
WORKERS=${WORKERS:-2}
EXPERIMENTS=${EXPERIMENTS:-"semantics structure geometry ablation robustness efficiency oracle
  sweep-appearance sweep-transients sweep-mono-prior sweep-label-noise"}
dirs=()
for e in $EXPERIMENTS; do
  cross experiment "scenarios/experiments/$e.yaml" --out "$OUT/$e" --datasets "$OUT/datasets" \
    --workers "$WORKERS" --no-progress
  dirs+=("$OUT/$e")
done
cross summarize "${dirs[@]}" --out docs/results.md
