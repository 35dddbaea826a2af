# tiny: two small towns and a dozen samples; seconds to generate. The tests use it.
name: tiny
seed: 0
towns:
  same_area:                     # train, val and test_same: disjoint places of these towns
    - {style: suburb, size_m: 160}
  cross_area:                    # test_cross: an unseen seed and a style held out of training
    - {style: village, size_m: 120}
splits: {train: 6, val: 2, test_same: 2, test_cross: 2}
split_layout: {cell_m: 30.0, val_share: 0.2, test_share: 0.25}
ground:
  model: equirect
  width: 256
  height: 128
  height_m: 2.5
  placement: both
satellite:
  size: 128
  mpp: 0.4                       # a 51 m tile
  position: central_quarter
  semi_positives: true
transients: {probability: 0.5}
render: {backend: mujoco}
