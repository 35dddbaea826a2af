# recipe-kitti: the localization recipe's goal figures on kitti-like under full supervision
# (docs/recipe.md): +-10 and +-180 deg, 3 training seeds, same-area and cross-area test splits,
# coarse-to-fine search.
# Dataset: the whole kitti-like scenario, 4500 samples (3000 train / 300 val / 600 test_same /
# 600 test_cross): its 1500-sample cut has 17 training drives, on which the recipe overfits
# (docs/recipe.md, "kitti-like: the levers and more drives"); 150 test samples of each split,
# spread over it (kitti-full.yaml's eval.subset: the first 150 are two or three drives).
# Runs: 3, 2000 steps each (scenarios/train/kitti-full.yaml).
# Estimated CPU time on 2 idle cores: ~8 min generation + ~80 min for the three runs at once (measured
# 2026-12-25 with the 320 x 96 front image, one thread each, evaluation included).
name: recipe-kitti
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    train_config: scenarios/train/kitti-full.yaml
overrides: {threads: 1}     # two experiment processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
