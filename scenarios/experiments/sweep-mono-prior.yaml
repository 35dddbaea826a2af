# sweep-mono-prior: structure and localization vs the quality of the monocular prior that the
# monocular-guided loss distils (testbed knob; the paper uses Depth Anything 3). One knob,
# `corruption` c, scales every corruption of the simulated prior (cross/data/derive.py
# MonoPriorConfig) from its default (c = 1): gamma range 1 +- 0.1 c, boundary width 2c px and
# blur 1.5c px, log-normal noise 0.03c; c = 0 is the true depth under an unknown scale. The
# scale range (0.3 - 3) stays: the prior never has metric scale. kitti-like, CROSS full
# supervision, c2f evaluation, depth analysis (its mono_prior row measures the prior itself).
# Plots: plots/loc_median_m-vs-corruption.png, plots/ori_median_deg-vs-corruption.png.
# Datasets: kitti-like, 600 samples (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 4 values x 2 seeds = 8 (a sweep: 2 seeds), 2000 steps each (scenarios/train/kitti-full.yaml).
# Estimated CPU time on 2 idle cores: ~2 min generation + 8 x ~34 min = ~4.5 h.
name: sweep-mono-prior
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
seeds: [0, 1]
splits: [test_same, test_cross]
search: c2f
analyses: [depth]
analysis_splits: [test_same]
