# kitti-like: a front pinhole camera 1.65 m above the road with KITTI's field of view
# (~81 deg horizontal; 1240x376 keeps KITTI's 1242x375 aspect at multiples of 8), frames
# every ~1 m along drives on the road graph (turns included; `sequence` in meta.json),
# 100 m north-up satellite tiles (512 px at KITTI's 0.195829 m/px), the camera within +-20 m
# of their centre.
# test_same holds disjoint stretches of the same drives' towns; test_cross an unseen town of a style
# no training town has (the village).
name: kitti-like
seed: 0
towns:
  same_area:
    - {style: suburb, size_m: 360, lane_density: 0.3}
    - {style: downtown, size_m: 320, lane_density: 0.3}
    # two more, varied training towns (docs/recipe.md, 'kitti-like: two more, more varied training
    # towns' and 'The front image at 320 x 96'): narrower roads and twice the trees; a radial layout
    - {style: downtown, size_m: 280, lane_density: 0.3, road_width_scale: 0.8, tree_density: 2.0}
    - {style: suburb, size_m: 320, lane_density: 0.3, layout: radial, road_width_scale: 0.75, tree_density: 1.8}
  cross_area:
    - {style: village, size_m: 320, lane_density: 0.3}
splits: {train: 3000, val: 300, test_same: 600, test_cross: 600}
split_layout: {cell_m: 60.0, val_share: 0.1, test_share: 0.2}
ground:
  model: pinhole
  width: 1240
  height: 376
  hfov_deg: 81.4
  height_m: 1.65
  placement: road
  sampling: trajectory
  frame_spacing_m: 1.0
  frames_per_sequence: 200
  clearance_m: 0.3
satellite:
  size: 512
  mpp: 0.195829
  position: near_center
  # The camera lies uniformly within +-20 m (per axis) of the tile centre: what a model sees in
  # the KITTI protocol, whose loaders (HighlyAccurate) shift the GPS-centred satmap by the
  # +-20 m perturbation. With a tile centred on the camera (the old 2 m), always answering the
  # tile centre is a 1.6 m median localizer and models learn that prior instead of matching
  # (sweep-tile-offset-short in docs/results.md). The KITTI export renders a 1280 px satmap
  # centred on the GPS antenna from the towns themselves (simworld/export/satmap.py), so the
  # loader's rotated, shifted crop never reaches a black border.
  center_jitter_m: 20.0
  semi_positives: false
transients: {probability: 0.5}
render: {backend: mujoco}
