# vigor-ablation: the localization ablation of the paper (tab:ablation, docs/ablations.md) on
# vigor-like data. Identical to vigor-full.yaml except for the name and the three ablation keys
# of `model`, written out at their full-CROSS defaults; the experiment overrides them per row:
#   (1) baseline      alignment 2d, matching pointwise, regression true
#   (2) + 3D-grounded alignment   alignment 3d, matching pointwise, regression true
#   (3) + structure-aware matching  alignment 3d, matching structure, regression true
#   (4) full CROSS    alignment 3d, matching structure, regression false
# (below: vigor-full.yaml's own notes)
# vigor-like, full supervision, sized for ~15 minutes on 2 CPU cores (scenarios/vigor-like.yaml,
# e.g. `simworld generate scenarios/vigor-like.yaml --limit 400`).
# Shrunk from the paper: 128x64 panoramas (paper ~1022x511) and 128 px tiles (paper 640), the
# small CNN encoder instead of frozen DINOv2, C = 16 (a width-8 CNN), D = 32, N = 64 nodes (paper 256), and a
# 9 x 9 x 9 = 729-hypothesis training grid (paper 17^3 = 4913). Same optimiser recipe, with a
# shorter warm-up (50 steps) and lr 3e-4 for the short run: 1000 steps, ~0.8 s a step on 2 idle cores
# (measured on vigor-full; 5-15 s a step when other jobs share the cores: use --max-steps).
name: vigor-ablation
seed: 0
device: auto
threads: 2
model:
  backbone: cnn
  cnn_width: 8
  feat_dim: 16
  embed_dim: 8
  depth_bins: 32
  num_nodes: 64
  alignment: 3d
  matching: structure
  regression: false
loss:
  supervision: full
  hypotheses: {mode: grid, n_xy: 9, n_yaw: 9, max_xy_m: 20.0, max_yaw_deg: 180.0}
  mono_weight: 0.1
  regression_yaw_weight: 10.0     # rows (1)-(3): L1 metres per radian of yaw error
data:
  ground_size: [128, 64]
  sat_size: 128
  translation_noise_m: 20.0       # VIGOR protocol: +-20 m box
  orientation_noise_deg: 180.0
optim:
  lr: 3.0e-4                     # paper 1e-4; higher for the short CPU schedule
  weight_decay: 0.01
  warmup_steps: 50
  grad_clip: 1.0
  batch_size: 8
  max_steps: 1000
  log_every: 1
eval:
  settings:                          # VIGOR: known (0 deg) and unknown (+-180 deg) orientation
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 0, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 0, translation_noise_m: 20, search: exhaustive}
  # exhaustive: 33 x 33 x 64 (180 deg) / 33 x 33 (0 deg); c2f: 9 x 9 x 32 then 3 x 5^3 refinements
  search: {n_xy: 33, n_yaw: 64, c2f_coarse_xy: 9, c2f_coarse_yaw: 32, c2f_fine_xy: 5,
           c2f_fine_yaw: 5, c2f_levels: 3, c2f_topk: 3}
  batch_size: 8
  val_every: 250
  val_max_samples: 32
