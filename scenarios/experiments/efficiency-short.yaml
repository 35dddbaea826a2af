# efficiency-short: efficiency.yaml cut to fit a session on 2 CPU cores: the same three ground
# resolutions, exhaustive and c2f, but ONE seed, with supervision-short's budget: 400 training
# steps per run (not 1000), one torch thread, the first 40 samples of each test split (and of
# each analysis). The 128x64 run has supervision-short's vigor full training (seed 0), so
# `--reuse-runs exp/supervision-short` adopts it. fps is measured on shared CPU cores: compare
# it within this table only.
# Estimated CPU time on 2 idle cores: 2 new runs x ~6 min + evaluation = ~20 min.
name: efficiency-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
  eval.settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
grid:
  data.ground_size: [[128, 64], [96, 48], [64, 32]]
seeds: [0]
splits: [test_same]
max_eval_samples: 40
