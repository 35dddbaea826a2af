# Paper-scale CROSS on vigor-like (GPU): frozen DINOv2 ViT-L/14 (fp16), C = 64, E = 8, D = 64
# bins over 1-100 m, N = 256 nodes, tau_0 = 0.07, K = 17^3 = 4913 training hypotheses, AdamW
# lr 1e-4 wd 0.01, 500 warm-up steps then cosine, clip 1.0, batch 8, 20 epochs; the authors'
# per-scale ranking terms with sqrt(stride) radii; lambda = 0.1.
# Fill in `model.weights` with a local DINOv2 ViT-L/14 state dict (dinov2_vitl14_pretrain.pth);
# nothing is downloaded. The ground tensor is 1024x512 (the paper's 1022 rounded to a multiple
# of 8); the encoder resizes it to the nearest multiple of the 14 px patch internally and
# resamples its features to the true strides. Supervision: set loss.supervision to weak_2dof or
# weak_3dof (batch 4 for weak_3dof, as the authors) for the weak settings.
name: paper-vigor
seed: 0
device: auto
model:
  backbone: dinov2_vitl14
  weights: /path/to/dinov2_vitl14_pretrain.pth
  vit_fp16: true
  feat_dim: 64
  embed_dim: 8
  depth_bins: 64
  depth_min_m: 1.0
  depth_max_m: 100.0
  num_nodes: 256
  temperature_init: 0.07
loss:
  supervision: full
  hypotheses: {mode: grid, n_xy: 17, n_yaw: 17, max_xy_m: 20.0, max_yaw_deg: 180.0}
  per_scale_terms: true
  per_scale_sqrt_radius: true
  mono_weight: 0.1
  chunk_size: 2048
  checkpoint_chunks: true
data:
  ground_size: [1024, 512]
  sat_size: 640
  translation_noise_m: 20.0
  orientation_noise_deg: 180.0
  num_workers: 8
optim:
  lr: 1.0e-4
  weight_decay: 0.01
  warmup_steps: 500
  grad_clip: 1.0
  batch_size: 8
  epochs: 20
  log_every: 10
eval:
  settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 0, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 0, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 45, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 45, translation_noise_m: 20, search: exhaustive}
  # the authors' inference grid: 33 x 33 in xy, 129 yaw steps for +-180 deg (1 for 0 deg)
  search: {n_xy: 33, n_yaw: 129, c2f_coarse_xy: 9, c2f_coarse_yaw: 33, c2f_fine_xy: 5,
           c2f_fine_yaw: 5, c2f_levels: 3, c2f_topk: 3, chunk_size: 4096}
  batch_size: 8
  val_every: 2000
  val_max_samples: 300
