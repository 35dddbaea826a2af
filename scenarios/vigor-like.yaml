# vigor-like: 2:1 panoramas ~2.5 m high on sidewalks and roads, 640 px satellite tiles at the
# VIGOR city's metres per pixel with the true position uniform in the tile's central quarter,
# and VIGOR's three semi-positive tiles. Same-area towns export as NewYork / Seattle, the
# cross-area towns (unseen seeds, the village style held out of training) as SanFrancisco /
# Chicago, as VIGOR's cross-area protocol.
name: vigor-like
seed: 0
towns:
  same_area:
    - {style: downtown, size_m: 320}
    - {style: suburb, size_m: 320}
  cross_area:
    - {style: village, size_m: 300}
    - {style: suburb, size_m: 300, tree_density: 1.5}
splits: {train: 3000, val: 300, test_same: 600, test_cross: 600}
split_layout: {cell_m: 40.0, val_share: 0.1, test_share: 0.2}
ground:
  model: equirect
  width: 1024
  height: 512
  height_m: 2.5
  height_jitter_m: 0.1
  placement: both
satellite:
  size: 640
  mpp: vigor                     # NewYork 0.113248, Seattle 0.100817, SanFrancisco 0.118141, Chicago 0.111262
  position: central_quarter
  semi_positives: true
transients: {probability: 0.5}
render: {backend: mujoco}
