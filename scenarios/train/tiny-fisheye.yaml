# tiny-fisheye: scenarios/train/tiny.yaml for scenarios/tiny-fisheye.yaml (square 64x64 fisheye images).
name: tiny-fisheye
seed: 0
device: cpu
threads: 1
model:
  backbone: cnn
  cnn_width: 8
  feat_dim: 16
  embed_dim: 8
  depth_bins: 16
  num_nodes: 16
loss:
  supervision: full
  hypotheses: {mode: grid, n_xy: 5, n_yaw: 5, max_xy_m: 10.0, max_yaw_deg: 180.0}
  mono_weight: 0.1
data:
  ground_size: [64, 64]
  sat_size: 64
  translation_noise_m: 10.0
  orientation_noise_deg: 180.0
optim:
  lr: 1.0e-3
  warmup_steps: 5
  batch_size: 2
  max_steps: 30
eval:
  settings:
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: exhaustive}
    - {orientation_noise_deg: 0, translation_noise_m: 10, search: c2f}
  search: {n_xy: 9, n_yaw: 16, c2f_coarse_xy: 5, c2f_coarse_yaw: 8, c2f_fine_xy: 3,
           c2f_fine_yaw: 3, c2f_levels: 2, c2f_topk: 2}
  batch_size: 2
  val_every: 10
