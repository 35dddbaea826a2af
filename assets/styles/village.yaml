# Town style "village": radial lanes without sidewalks, large plots, pitched roofs, many trees.
# Every key of simworld.assets.Style; ranges are [low, high], colours linear RGB.
name: village
layout: radial
block_m: [70.0, 100.0]
jitter_m: 0.0
local_width_m: [5.0, 6.0]
main_width_m: 7.5
p_main: 0.0
p_remove: 0.2
n_culdesac: 0.15
sidewalk_m: 0.0
parcel_m2: [500.0, 1100.0]
setback_m: [2.0, 3.5]
floors: [1, 2]
floor_m: 2.8
p_pitched: 0.95
coverage: [0.15, 0.28]
p_park: 0.15
p_parking: 0.03
paved_lots: false
street_tree_m: 18.0
park_tree_m2: 70.0
yard_tree_p: 0.8
tree_mix:
  conifer: 0.35
  broadleaf: 0.65
wall_palette:
  - [0.92, 0.88, 0.78]
  - [0.78, 0.55, 0.42]
  - [0.85, 0.82, 0.70]
  - [0.70, 0.62, 0.52]
roof_palette:
  - [0.60, 0.28, 0.18]
  - [0.50, 0.22, 0.15]
  - [0.35, 0.30, 0.28]
grass_rgb: [0.40, 0.58, 0.24]
road_rgb: [0.42, 0.40, 0.38]
developed_rgb: [0.66, 0.62, 0.55]
outline_p: 0.0
max_footprint_m: [22.0, 13.0]
tall_windows: true
