# recipe-kitti: the localization recipe's goal figures on kitti-like under full supervision
# (docs/recipe.md): +-10 and +-180 deg, 3 training seeds, same-area and cross-area test splits,
# coarse-to-fine search.
# Dataset: kitti-like 1500 samples (1000 train / 100 val / 200 test_same / 200 test_cross);
# the first 150 test samples of each split.
# Runs: 3, 1000 steps each (scenarios/train/kitti-full.yaml).
# Estimated CPU time on 2 idle cores: ~4 min generation + 3 x ~20 min.
name: recipe-kitti
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 1500
    train_config: scenarios/train/kitti-full.yaml
overrides: {threads: 1}     # two experiment processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
