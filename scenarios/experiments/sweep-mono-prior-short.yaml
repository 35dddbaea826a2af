# sweep-mono-prior-short: sweep-mono-prior.yaml cut to fit a session on 2 CPU cores: the same
# corruption 0 / 1 / 2 / 4 of the simulated prior on kitti-like full, but ONE seed, c2f, with
# supervision-short's budget: 400 training steps per run (not 1000), one torch thread, the first
# 40 samples of each test split (and of each analysis).
# Estimated CPU time on 2 idle cores: 4 runs x ~8 min = ~35 min.
name: sweep-mono-prior-short
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
train_config: scenarios/train/kitti-full.yaml
variants:
  - name: corruption0
    x: 0.0
    overrides:
      data.mono_prior: {gamma_min: 1.0, gamma_max: 1.0, boundary_width_px: 0,
                        boundary_blur_px: 0.0, noise_std: 0.0}
  - name: corruption1
    x: 1.0
    overrides:
      data.mono_prior: {gamma_min: 0.9, gamma_max: 1.1, boundary_width_px: 2,
                        boundary_blur_px: 1.5, noise_std: 0.03}
  - name: corruption2
    x: 2.0
    overrides:
      data.mono_prior: {gamma_min: 0.8, gamma_max: 1.2, boundary_width_px: 4,
                        boundary_blur_px: 3.0, noise_std: 0.06}
  - name: corruption4
    x: 4.0
    overrides:
      data.mono_prior: {gamma_min: 0.6, gamma_max: 1.4, boundary_width_px: 8,
                        boundary_blur_px: 6.0, noise_std: 0.12}
x_key: corruption
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
search: c2f
analyses: [depth]
analysis_splits: [test_same]
max_eval_samples: 40
max_analysis_samples: 40
