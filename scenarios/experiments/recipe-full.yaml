# recipe-full: the localization recipe's goal figures on vigor-like under full supervision
# (docs/recipe.md): known orientation and +-180 deg, 3 training seeds, same-area and cross-area
# test splits, coarse-to-fine search (exhaustive: efficiency.yaml). kitti-like's full-supervision
# recipe is its own experiment (recipe-kitti.yaml), so each reruns when its recipe changes.
# Dataset: vigor-like 2000 samples (1333 train / 133 val / 267 test_same / 267 test_cross);
# the first 150 test samples of each split.
# Runs: 3, 2000 steps each (scenarios/train/vigor-full.yaml with its cosine schedule stretched
# from 1000 to 2000 steps: at 1000 one training seed in three stalls at 3-6 m on this dataset,
# at 2000 all three localize, docs/recipe.md "A longer schedule"; vigor-full.yaml keeps 1000
# steps, the main job's 30-minute budget on 800 samples).
# Estimated CPU time on 2 cores: ~7 min generation + 3 x ~80 min with two runs sharing them.
name: recipe-full
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
    train_config: scenarios/train/vigor-full.yaml
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
