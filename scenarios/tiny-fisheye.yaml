# tiny-fisheye: a 190-degree equidistant fisheye (robot and car rigs) 1.5 m above the ground
# in two small towns; seconds to generate. The tests use it to carry the fourth ground camera
# model through render, write, load, training and evaluation (SPEC section 1, "fisheye").
name: tiny-fisheye
seed: 0
towns:
  same_area:
    - {style: suburb, size_m: 160}
  cross_area:
    - {style: village, size_m: 120}
splits: {train: 6, val: 2, test_same: 2, test_cross: 2}
split_layout: {cell_m: 30.0, val_share: 0.2, test_share: 0.25}
ground:
  model: fisheye
  width: 192
  height: 192
  hfov_deg: 190.0                # the image circle spans the width: 95 degrees off the axis
  height_m: 1.5
  placement: both
satellite:
  size: 128
  mpp: 0.4
  position: central_quarter
  semi_positives: false
transients: {probability: 0.5}
render: {backend: mujoco}
