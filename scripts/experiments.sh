#!/usr/bin/env bash
# Every paper analysis / ablation / sweep experiment, one after another on this machine, then
# docs/results.md (docs/experiments.md: about 40 h on 2 idle CPU cores). The experiments share
# one dataset folder (a dataset is generated once for all experiments that use it). Rerunning
# resumes: finished runs are skipped, a killed run continues from its latest checkpoint.
# EXPERIMENTS="semantics structure" picks a subset; OUT (default exp) is the output root.
# SHORT=1 runs the session-sized cuts instead (supervision-short first, then every *-short.yaml;
# ~5 h), tests of the runner whose summary goes to $OUT/results-short.md, not docs/. Each
# experiment adopts the finished runs of the ones before it that train identically
# (--reuse-runs, cross/experiments/reuse.py), so e.g. the full-supervision runs train once.
set -euo pipefail
cd "$(dirname "$0")/.."
. .venv/bin/activate
OUT=${OUT:-exp}
WORKERS=${WORKERS:-2}
if [ "${SHORT:-0}" = 1 ]; then
  DEFAULT="supervision-short semantics-short structure-short sweep-mono-weight-short geometry-short
    ablation-short robustness-short efficiency-short oracle-short sweep-appearance-short
    sweep-transients-short sweep-mono-prior-short sweep-label-noise-short"
  SUMMARY="$OUT/results-short.md"
else
  DEFAULT="recipe-full recipe-kitti recipe-weak supervision semantics structure geometry ablation robustness
    efficiency oracle sweep-appearance sweep-transients sweep-mono-prior sweep-label-noise"
  SUMMARY=docs/results.md
fi
EXPERIMENTS=${EXPERIMENTS:-$DEFAULT}
dirs=()
for e in $EXPERIMENTS; do
  reuse=()
  if [ ${#dirs[@]} -gt 0 ]; then reuse=(--reuse-runs "${dirs[@]}"); fi
  cross experiment "scenarios/experiments/$e.yaml" --out "$OUT/$e" --datasets "$OUT/datasets" \
    --workers "$WORKERS" --no-progress "${reuse[@]}"
  dirs+=("$OUT/$e")
done
cross summarize "${dirs[@]}" --out "$SUMMARY"
