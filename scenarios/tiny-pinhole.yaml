# tiny-pinhole: the kitti-like setting in miniature (front pinhole camera 1.65 m above the road,
# frames ~1 m apart along drives, satellite tiles centred near the camera); seconds to
# generate. The tests use it for pinhole renders and the KITTI export.
name: tiny-pinhole
seed: 0
towns:
  same_area:
    - {style: suburb, size_m: 200, lane_density: 0.3}
  cross_area:
    - {style: village, size_m: 180}
splits: {train: 6, val: 2, test_same: 2, test_cross: 2}
split_layout: {cell_m: 40.0, val_share: 0.2, test_share: 0.25}
ground:
  model: pinhole
  width: 320
  height: 96
  hfov_deg: 81.4
  height_m: 1.65
  placement: road
  sampling: trajectory
  frame_spacing_m: 1.0
  frames_per_sequence: 40
  clearance_m: 0.3
satellite:
  size: 128
  mpp: 0.4
  position: near_center
  center_jitter_m: 2.0
  semi_positives: false
transients: {probability: 0.5}
render: {backend: mujoco}
