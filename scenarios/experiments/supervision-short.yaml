# supervision-short: supervision.yaml cut to fit one working session on 2 CPU cores (~2 h):
# same datasets, settings, seeds and splits, but 400 training steps per run (not 1000), one
# torch thread per run (so it can share the machine), coarse-to-fine search only and the
# first 40 samples of each test split. Numbers from it are a brief-training snapshot; the
# full-length comparison is supervision.yaml. It also runs the semantics and depth analyses
# on test_same (first 40 samples): the paper's semantics and structure tables, full vs weak.
name: supervision-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
    train_config: "scenarios/train/vigor-{supervision}.yaml"
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
    train_config: "scenarios/train/kitti-{supervision}.yaml"
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
grid:
  loss.supervision: [full, weak_2dof, weak_3dof]
seeds: [0, 1, 2]
splits: [test_same, test_cross]
max_eval_samples: 40
search: c2f
analyses: [semantics, depth]
analysis_splits: [test_same]
max_analysis_samples: 40
