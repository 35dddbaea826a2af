# sweep-label-noise: 2-DoF weak supervision vs the quality of its one true label (testbed knob):
# data.yaw_label_noise_deg, the sigma of a Gaussian offset fixed per (seed, sample) on the
# training yaw label, at 0 / 5 / 10 / 20 deg (cross/train/label_noise.py). The other weak label,
# the GPS-like translation box data.translation_noise_m, stays at the config's +-20 m.
# Evaluated with c2f at the config's settings (0 / +-45 / +-180 deg).
# Plots: plots/loc_median_m-vs-yaw_label_noise_deg.png, plots/ori_median_deg-vs-....png.
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 4 values x 2 seeds = 8 (a sweep: 2 seeds), 1000 steps each
# (scenarios/train/vigor-weak_2dof.yaml).
# Estimated CPU time on 2 idle cores: ~4 min generation + 8 x ~16 min = ~2.2 h.
name: sweep-label-noise
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-weak_2dof.yaml
grid:
  data.yaw_label_noise_deg: [0.0, 5.0, 10.0, 20.0]
x_key: data.yaw_label_noise_deg
seeds: [0, 1]
splits: [test_same, test_cross]
search: c2f
