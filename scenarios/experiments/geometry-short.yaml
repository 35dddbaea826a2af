# geometry-short: geometry.yaml cut to fit a session on 2 CPU cores: the same two rows (cross,
# wo-hr) on the same kitti-like dataset and 3 seeds, c2f, with supervision-short's budget: 400
# training steps per run (not 1000), one torch thread, the first 40 samples of each test split
# (and of each analysis). The cross runs have supervision-short's kitti full training, so
# `--reuse-runs exp/supervision-short` adopts them.
# Estimated CPU time on 2 idle cores: 3 new runs x ~8 min + analyses = ~30 min.
name: geometry-short
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
    train_config: scenarios/train/kitti-full.yaml
variants:
  - name: cross
    overrides: {model.objective: {kind: ranking}}
  - name: wo-hr
    overrides: {model.objective: {kind: regression}}
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
analyses: [geometry]
analysis_splits: [test_cross]
max_eval_samples: 40
max_analysis_samples: 40
