# supervision: full vs 2-DoF weak vs 3-DoF weak (the paper's tab:vigor-full / tab:vigor-weak /
# tab:kitti-full / tab:kitti-weak comparison), 3 seeds, on vigor-like and kitti-like, same-area
# and cross-area test splits, on the localization recipe (docs/recipe.md): each run uses the
# recipe config of its dataset and supervision (scenarios/train/{vigor,kitti}-*.yaml) with the
# recipe experiments' datasets and 2000-step schedule, so its runs are those of recipe-full,
# recipe-kitti and recipe-weak and are adopted from them (`--reuse-runs exp/recipe-full
# exp/recipe-kitti exp/recipe-weak`); only kitti-like's weak rows train here.
# Datasets: vigor-like 2000 samples (recipe-full's), kitti-like the whole scenario (4500,
# recipe-kitti's); the first 150 test samples of each split (kitti: spread over the split).
# Runs: 2 datasets x 3 supervisions x 3 seeds = 18, 2000 steps each; 6 to train after the
# recipe experiments (~70 min each on one of 2 cores).
# Expected (paper): full < 2-DoF < 3-DoF in median error, all far below the initial pose's.
name: supervision
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
    train_config: "scenarios/train/vigor-{supervision}.yaml"
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    train_config: "scenarios/train/kitti-{supervision}.yaml"
grid:
  loss.supervision: [full, weak_2dof, weak_3dof]
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 150
