# sweep-mono-weight-short: structure and localization vs the weight lambda of the monocular-
# guided loss (testbed follow-up of the flat-depth finding in docs/results.md: with
# loss.reduction mean, the paper's lambda = 0.1 leaves the mono loss negligible next to the
# ranking loss). kitti-like, CROSS full supervision, lambda 0 / 0.1 / 1 / 10, ONE seed, c2f, with
# supervision-short's budget: 400 training steps per run, one torch thread, the first 40
# samples of each test split and of the depth analysis. With kitti-like's +-20 m tile offset,
# lambda 0.1 trains as sweep-tile-offset-short's cross_jitter20 run (same dataset content), so
# `--reuse-runs exp/sweep-tile-offset-short` adopts it.
# Plots: plots/loc_median_m-vs-mono_weight.png, plots/ori_median_deg-vs-mono_weight.png.
# Estimated CPU time on 2 idle cores: ~3 min generation + 3 new runs x ~8 min = ~30 min.
name: sweep-mono-weight-short
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
train_config: scenarios/train/kitti-full.yaml
grid:
  loss.mono_weight: [0.0, 0.1, 1.0, 10.0]
x_key: loss.mono_weight
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
max_eval_samples: 40
search: c2f
analyses: [depth]
analysis_splits: [test_same]
max_analysis_samples: 40
