# kitti-like, 2-DoF weak supervision (true yaw, noisy translation): vigor-weak_2dof.yaml's
# recipe (docs/recipe.md) on kitti-full.yaml's inputs, ported without a kitti-like weak
# measurement of its own (scenarios/kitti-like.yaml, the whole scenario; the supervision
# experiment trains it). Shrunk from the paper: 320x96 front images (paper 1024 wide) and 128 px
# tiles (paper 512), a frozen ImageNet EfficientNet-Lite0 instead of the frozen DINOv2 (both
# frozen encoders under a trained DPT decoder), C = 16, D = 32, N = 64 nodes (paper 256), a
# 9 x 9 x 9 training grid around the noisy translation with the true yaw (paper 17^3; the score
# is max-pooled over translation, the yaw ranked). The levers of vigor-weak_2dof.yaml: centred
# semantic embeddings, the mono loss (weight 1) with the prior's scale anchor and alone on the
# depth (the ranking does not train it), the prior's sky at its far plane, lr 1e-3; of
# kitti-full.yaml: the structure head reads the ray elevation and starts at ~8 m depth, nodes
# beyond 30 m are picked last, and batches are augmented exactly (tile quarter turns with the
# poses, half the samples mirrored east-west with the tile and the pose). Local negatives need
# the true pose, so weak supervision has none.
name: kitti-weak_2dof
seed: 0
device: auto
threads: 2
model:
  backbone: efficientnet_lite0
  freeze_backbone: true
  feat_dim: 16
  embed_dim: 8
  embed_center: true               # as vigor-weak_2dof.yaml (docs/recipe.md, "Centred embeddings")
  depth_bins: 32
  num_nodes: 64
  depth_ray_input: true
  depth_init_m: 8.0
  node_max_range_m: 30.0
loss:
  supervision: weak_2dof
  hypotheses: {mode: grid, n_xy: 9, n_yaw: 9, max_xy_m: 20.0, max_yaw_deg: 180.0}
  mono_weight: 1.0
  mono_scale_weight: 1.0           # the prior's scale anchor (vigor-weak_2dof.yaml)
  rank_trains_depth: false         # depth trained by the mono loss alone (vigor-weak_2dof.yaml)
data:
  ground_size: [320, 96]        # 160 x 48 before 2026-12-25 (docs/recipe.md, 'The front image at 320 x 96')
  sat_size: 128
  translation_noise_m: 20.0       # KITTI protocol: +-20 m
  orientation_noise_deg: 10.0     # weak labels: +-10 deg (set 180 for the hard setting)
  augment: {sat_rot90: true, mirror: true}   # as kitti-full.yaml
  mono_prior: {sky_depth_m: 100.0}  # the prior's sky at its far plane (vigor-weak_2dof.yaml)
optim:
  lr: 1.0e-3                     # paper 1e-4; as vigor-weak_2dof.yaml and kitti-full.yaml
  weight_decay: 0.01
  warmup_steps: 50
  grad_clip: 1.0
  batch_size: 8
  max_steps: 1000
  log_every: 1
eval:
  settings:                          # KITTI: +-10 deg and +-180 deg orientation noise
    - {orientation_noise_deg: 10, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 10, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
  # exhaustive: 33 x 33 x 17 (10 deg) / 33 x 33 x 64 (180 deg) = 18513 / 69696 hypotheses;
  # c2f: 17 x 17 x 5 (10 deg) / 17 x 17 x 32, then 3 levels of 5^3 around 8 seeds
  search: {n_xy: 33, n_yaw: 64, c2f_coarse_xy: 17, c2f_coarse_yaw: 32, c2f_fine_xy: 5,
           c2f_fine_yaw: 5, c2f_levels: 3, c2f_topk: 8, c2f_peaks: true}
  batch_size: 8
  val_every: 250
  val_max_samples: 48
  # the 48 validation (and an experiment's max_eval_samples test) samples spread over the
  # split: its first 48 are one stretch of one drive (docs/recipe.md)
  subset: spread
