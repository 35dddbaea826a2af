# recipe-weak: the localization recipe's goal figures under weak supervision (docs/recipe.md):
# vigor-like 2-DoF weak (true yaw, noisy translation; evaluated at +-45 deg, and 0 / +-180) and
# 3-DoF weak (only the noisy pose; +-180 deg, and 0 / +-45), 3 seeds, same-area and cross-area
# test splits, coarse-to-fine search. Dataset as recipe-full.yaml's vigor-like (share
# `--datasets`); the first 150 test samples of each split.
# Runs: 2 x 3 = 6, 2000 steps each (scenarios/train/vigor-weak_{2dof,3dof}.yaml with the
# schedule stretched as recipe-full's: the 2-DoF ranking starts after a seed-dependent wait of
# 150-1100 steps, docs/recipe.md).
# Estimated CPU time on 2 cores: 6 x ~65 min with two runs sharing them (~3.3 h).
name: recipe-weak
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
    train_config: "scenarios/train/vigor-{supervision}.yaml"
grid:
  loss.supervision: [weak_2dof, weak_3dof]
overrides: {threads: 1, optim.max_steps: 2000}     # two experiment processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
