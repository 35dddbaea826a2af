# supervision: full vs 2-DoF weak vs 3-DoF weak (the paper's comparison), 3 seeds, on vigor-like
# and kitti-like, same-area and cross-area test splits. Each run uses the ~15-minute CPU
# config of its dataset and supervision (scenarios/train/{vigor,kitti}-*.yaml): 18 runs, about
# 5 hours on 2 CPU cores plus generation. Expected (paper): full < 2-DoF < 3-DoF in median
# error, all far below the initial pose's error.
name: supervision
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
    train_config: "scenarios/train/vigor-{supervision}.yaml"
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
    train_config: "scenarios/train/kitti-{supervision}.yaml"
grid:
  loss.supervision: [full, weak_2dof, weak_3dof]
seeds: [0, 1, 2]
splits: [test_same, test_cross]
