# tiny: the experiment the tests run (seconds): the tiny dataset, full vs 2-DoF weak, 2 seeds.
name: tiny
datasets:
  - {name: tiny, scenario: scenarios/tiny.yaml}
train_config: scenarios/train/tiny.yaml
overrides:
  optim.max_steps: 4
  eval.val_every: 0
  eval.settings: [{orientation_noise_deg: 180, translation_noise_m: 10, search: c2f}]
grid:
  loss.supervision: [full, weak_2dof]
seeds: [0, 1]
splits: [test_same]
