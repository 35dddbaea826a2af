# oracle-short: oracle.yaml cut to fit a session on 2 CPU cores: the oracle analysis on vigor-
# like CROSS full runs, now 3 seeds, c2f, with supervision-short's budget: 400 training steps
# per run (not 1000), one torch thread, the first 40 samples of each test split (and of each
# analysis). Every run has supervision-short's vigor full training, so `--reuse-runs
# exp/supervision-short` adopts all three and only the evaluation and the oracle analysis run.
# Estimated CPU time on 2 idle cores: 3 x ~4 min (evaluation + analysis).
name: oracle-short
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
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
analyses: [oracle]
analysis_splits: [test_same, test_cross]
max_eval_samples: 40
max_analysis_samples: 40
