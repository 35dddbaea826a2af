# robustness: robustness to the initial translation noise (paper tab:noise) on vigor-like
# same-area: one CROSS model per seed (full supervision, trained with the +-20 m box),
# evaluated with initial translation noise +-10 / 20 / 30 / 40 m and unknown orientation
# (+-180 deg). Two searches per noise: c2f (its coarse 9 x 9 grid spans the noise box, so its
# step grows with the noise) and exhaustive with n_xy scaled to keep a 1.25 m step
# (17 / 33 / 49 / 65 per axis); the exhaustive +-40 m setting scores 65 x 65 x 64 hypotheses
# per sample, the slowest part of this experiment. No retraining per noise level.
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same).
# Runs: 1 setting x 3 seeds = 3, 1000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: ~4 min generation + 3 x ~25 min = ~1.3 h.
name: robustness
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
overrides:
  eval.settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 30, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 40, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: exhaustive, n_xy: 17}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive, n_xy: 33}
    - {orientation_noise_deg: 180, translation_noise_m: 30, search: exhaustive, n_xy: 49}
    - {orientation_noise_deg: 180, translation_noise_m: 40, search: exhaustive, n_xy: 65}
seeds: [0, 1, 2]
splits: [test_same]
