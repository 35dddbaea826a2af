# ablation-short: ablation.yaml cut to fit a session on 2 CPU cores (~30 min with two
# processes per seed): the same four rows (baseline, 3dga, 3dga+sam, cross) on the same
# vigor-like dataset and 3 seeds, but 400 training steps per run (not 1000), one torch thread
# per run, c2f search only and the first 40 test_same samples. The cross row trains exactly as
# supervision-short's vigor full runs, so `--reuse-runs exp/supervision-short` adopts them.
# Estimated CPU time on 2 idle cores: 9 new runs x ~7 min (3 were run in session 2).
name: ablation-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-ablation.yaml
variants:
  - name: baseline
    overrides: {model.objective: {kind: regression, alignment: 2d}, model.matching: {kind: pointwise}}
  - name: 3dga
    overrides: {model.objective: {kind: regression, alignment: 3d}, model.matching: {kind: pointwise}}
  - name: 3dga+sam
    overrides: {model.objective: {kind: regression, alignment: 3d}, model.matching: {kind: structure}}
  - name: cross
    overrides: {model.objective: {kind: ranking}, model.matching: {kind: structure}}
seeds: [0, 1, 2]
splits: [test_same]
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
search: c2f
max_eval_samples: 40
