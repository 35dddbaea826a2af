# robustness-short: robustness.yaml cut to fit a session on 2 CPU cores: the same vigor-like
# CROSS full models (3 seeds) evaluated with initial translation noise +-10 / 20 / 30 / 40 m at
# +-180 deg, but c2f only (the exhaustive rows' 65 x 65 x 64 grid is the slow part), with
# supervision-short's budget: 400 training steps per run (not 1000), one torch thread, the first
# 40 samples of each test split (and of each analysis). The models are supervision-short's vigor
# full runs (the validation setting, the first one, is the same), so `--reuse-runs
# exp/supervision-short` adopts them: no training.
# Estimated CPU time on 2 idle cores: 3 x ~3 min (evaluation).
name: robustness-short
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
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 30, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 40, search: c2f}
seeds: [0, 1, 2]
splits: [test_same]
max_eval_samples: 40
search: c2f
