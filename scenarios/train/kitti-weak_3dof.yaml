# kitti-like, 3-DoF weak supervision (only the noisy pose): the CPU recipe of kitti-full.yaml
# (docs/recipe.md), untested on kitti-like weak labels (scenarios/kitti-like.yaml, e.g. `simworld
# generate scenarios/kitti-like.yaml --limit 1500`). Shrunk from the paper: 320x96 front images
# (paper 1024 wide) and 128 px tiles (paper 512), a frozen ImageNet EfficientNet-Lite0 instead of
# the frozen DINOv2 (both frozen encoders under a trained DPT decoder), C = 16, D = 32, N = 64
# nodes (paper 256), a 7 x 7 x 9 training grid per pair around its noisy pose (paper 17^3), batch
# 4 (4 x 4 pairs, as the authors). The recipe's other levers: the structure head reads the ray
# elevation and starts at ~8 m depth, the mono loss weighs 1 (mean over pixels) and anchors the
# log-scale to the prior's, nodes beyond 30 m are picked last, and batches are augmented exactly
# (tile quarter turns with the poses). Local negatives need the true pose, so weak supervision has
# none.
name: kitti-weak_3dof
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
  supervision: weak_3dof
  hypotheses: {mode: grid, n_xy: 7, n_yaw: 9, max_xy_m: 20.0, max_yaw_deg: 180.0}
  mono_weight: 1.0
  mono_scale_weight: 1.0           # the prior is metric up to a per-image error (docs/recipe.md)
data:
  ground_size: [320, 96]        # 160 x 48 before 2026-12-25 (docs/recipe.md, 'The front image at 320 x 96')
  sat_size: 128
  translation_noise_m: 20.0       # KITTI protocol: +-20 m
  orientation_noise_deg: 10.0     # weak labels: +-10 deg (set 180 for the hard setting)
  augment: {sat_rot90: true}
optim:
  lr: 3.0e-4                     # paper 1e-4; higher for the short CPU schedule
  weight_decay: 0.01
  warmup_steps: 50
  grad_clip: 1.0
  batch_size: 4          # B x B pairs (the authors use 4 for 3-DoF weak)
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
