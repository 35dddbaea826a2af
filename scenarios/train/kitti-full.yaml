# kitti-like, full supervision: the CPU recipe (docs/recipe.md), ~50 min per run at one thread
# on an idle core (~80 min three at a time on 2 cores), trained on the whole scenario
# (`simworld generate scenarios/kitti-like.yaml`, 3000 training samples: on a 1500-sample cut it
# overfits, docs/recipe.md).
# Shrunk from the paper: 320x96 front images (paper 1024 wide) and 128 px tiles (paper 512), a
# frozen ImageNet EfficientNet-Lite0 instead of the frozen DINOv2 (both frozen encoders under a
# trained DPT decoder), C = 16, D = 32, N = 64 nodes (paper 256), a 9 x 9 x 9 training grid
# (paper 17^3) plus 256 negatives within 3 m / 15 deg of the truth, the grid shifted per sample
# by up to half a step in x and y (a fixed grid lets the score peak between its points). The
# recipe's other levers, each measured in docs/recipe.md: the structure head reads the ray
# elevation and starts at ~8 m depth, the mono loss weighs 1 (mean over pixels) and anchors the
# log-scale to the prior's, nodes beyond 30 m are picked last, batches are augmented exactly
# (tile quarter turns with the pose, and half the samples mirrored east-west with the tile and
# the pose: a pinhole image cannot roll, but it mirrors exactly), and the ranking's target is
# a Gaussian of 0.5 m / 2 deg around the truth (as vigor-full.yaml's).
# Search: coarse 17 x 17 x 32 seeded at its 8 best local maxima, then 3 finer levels.
name: kitti-full
seed: 0
device: auto
threads: 2
model:
  backbone: efficientnet_lite0
  freeze_backbone: true
  feat_dim: 16
  embed_dim: 8
  depth_bins: 32
  num_nodes: 64
  depth_ray_input: true
  depth_init_m: 8.0
  node_max_range_m: 30.0
loss:
  supervision: full
  hypotheses: {mode: grid, n_xy: 9, n_yaw: 9, max_xy_m: 20.0, max_yaw_deg: 180.0,
               n_local: 256, local_xy_m: 3.0, local_yaw_deg: 15.0,
               jitter_xy: true}          # the grid shifted per sample (docs/recipe.md)
  mono_weight: 1.0
  soft_target_xy_m: 0.5            # Gaussian target around the truth (not the paper): keeps the
  soft_target_yaw_deg: 2.0         # score's basin wider than the search grid (docs/recipe.md)
  mono_scale_weight: 1.0           # the prior is metric up to a per-image error (docs/recipe.md)
data:
  ground_size: [320, 96]        # 160 x 48 before 2026-12-25 (docs/recipe.md, 'The front image at 320 x 96')
  sat_size: 128
  translation_noise_m: 20.0       # KITTI protocol: +-20 m
  orientation_noise_deg: 180.0
  augment: {sat_rot90: true, mirror: true}   # mirror: docs/recipe.md, 'An exact mirror'
optim:
  lr: 1.0e-3                     # paper 1e-4; higher for the short CPU schedule (docs/recipe.md)
  weight_decay: 0.01
  warmup_steps: 50
  grad_clip: 1.0
  batch_size: 8
  max_steps: 2000                # 1000 still improved at its end (docs/recipe.md, 2026-12-21)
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
