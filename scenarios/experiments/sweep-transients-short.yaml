# sweep-transients-short: sweep-transients.yaml cut to fit a session on 2 CPU cores: the same
# transient probability 0 / 0.5 / 1 (one vigor-like dataset each), but ONE seed, c2f, with
# supervision-short's budget: 400 training steps per run (not 1000), one torch thread, the first
# 40 samples of each test split (and of each analysis).
# Estimated CPU time on 2 idle cores: 3 x ~4 min generation + 3 runs x ~8 min = ~40 min.
name: sweep-transients-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
grid:
  scenario.transients.probability: [0.0, 0.5, 1.0]
x_key: scenario.transients.probability
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 40
