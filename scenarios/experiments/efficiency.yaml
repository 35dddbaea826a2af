# efficiency: accuracy vs speed (paper tab:efficiency) on vigor-like same-area: CROSS (full
# supervision) trained and evaluated at three ground resolutions, 128x64 (the CPU config),
# 96x48 and 64x32 panoramas (the paper: 1022 / 714 / 504), the satellite tile kept at 128 px;
# each evaluated with exhaustive search and with coarse-to-fine (c2f) at +-180 deg. The tables'
# fps column is inference samples per second (model + search) on the machine that ran it, so
# compare it only within one results.md; CPU timings on shared cores are noisy.
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same).
# Runs: 3 resolutions x 2 seeds = 6 (2 seeds: a resolution table, not a headline comparison),
# 1000 steps each (scenarios/train/vigor-full.yaml; smaller images train faster).
# Estimated CPU time on 2 idle cores: ~4 min generation + 6 x ~13 min = ~1.4 h.
name: efficiency
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
overrides:
  eval.settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
grid:
  data.ground_size: [[128, 64], [96, 48], [64, 32]]
seeds: [0, 1]
splits: [test_same]
