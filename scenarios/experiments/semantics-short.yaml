# semantics-short: semantics.yaml cut to fit a session on 2 CPU cores: the same three rows
# (full, weak_2dof, wo-sam) on the same vigor-like dataset and 3 seeds, but with
# supervision-short's budget: 400 training steps per run (not 1000), one torch thread, c2f
# search only and the first 40 samples of each test split (and of the semantics analysis). The
# full and weak_2dof runs have supervision-short's exact training configs, so
# `--reuse-runs exp/supervision-short` copies them instead of training them again.
# Estimated CPU time on 2 idle cores: 3 new runs x ~7 min = ~25 min.
name: semantics-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
    train_config: "scenarios/train/vigor-{supervision}.yaml"
variants:
  - name: full
    overrides: {loss.supervision: full}
  - name: weak_2dof
    overrides: {loss.supervision: weak_2dof}
  - name: wo-sam
    overrides: {loss.supervision: full, model.matching: {kind: pointwise}}
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0, 1, 2]
splits: [test_same, test_cross]
max_eval_samples: 40
search: c2f
analyses: [semantics]
analysis_splits: [test_same, test_cross]
max_analysis_samples: 40
