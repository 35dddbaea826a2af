# recipe-full: the localization recipe's goal figures under full supervision (docs/recipe.md):
# vigor-like (known orientation and +-180 deg) and kitti-like (+-10 and +-180 deg), 3 seeds,
# same-area and cross-area test splits, coarse-to-fine search (exhaustive: efficiency.yaml).
# Datasets: vigor-like 2000 samples (1333 train / 133 val / 267 test_same / 267 test_cross),
# kitti-like 1500 (1000 / 100 / 200 / 200); the first 150 test samples of each split.
# Runs: 2 x 3 = 6, 1000 steps each (scenarios/train/{vigor,kitti}-full.yaml).
# Estimated CPU time on 2 idle cores: ~15 min generation + 6 x ~20 min = ~2.2 h; two
# experiment processes (this and recipe-weak.yaml) share 2 cores at ~1.6x each.
name: recipe-full
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
    train_config: scenarios/train/vigor-full.yaml
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 1500
    train_config: scenarios/train/kitti-full.yaml
overrides: {threads: 1}     # two experiment processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
