# Town style "downtown": a dense grid of wide streets, block-filling buildings and towers.
# Every key of simworld.assets.Style; ranges are [low, high], colours linear RGB.
name: downtown
layout: grid
block_m: [48.0, 66.0]
jitter_m: 2.5
local_width_m: [11.0, 12.5]
main_width_m: 15.0
p_main: 0.35
p_remove: 0.05
n_culdesac: 0.0
sidewalk_m: 3.5                 # >= 3 m: street trees stand on the sidewalk, 1.2 m from the kerb
parcel_m2: [260.0, 650.0]
setback_m: [0.8, 1.5]
floors: [3, 14]                 # a range of >= 4 floors: most buildings low, a few towers
floor_m: 3.3
p_pitched: 0.05
coverage: [0.55, 0.85]
p_park: 0.06
p_parking: 0.08
paved_lots: true
street_tree_m: 11.0
park_tree_m2: 90.0
yard_tree_p: 0.0
tree_mix:
  conifer: 0.0
  broadleaf: 1.0
wall_palette:
  - [0.60, 0.62, 0.65]
  - [0.72, 0.68, 0.60]
  - [0.45, 0.50, 0.58]
  - [0.80, 0.78, 0.74]
  - [0.55, 0.42, 0.35]
roof_palette:
  - [0.26, 0.26, 0.28]
  - [0.78, 0.77, 0.72]
  - [0.48, 0.36, 0.30]
  - [0.36, 0.45, 0.33]
  - [0.55, 0.58, 0.62]
grass_rgb: [0.34, 0.53, 0.24]
road_rgb: [0.32, 0.32, 0.33]
developed_rgb: [0.58, 0.57, 0.55]
outline_p: 0.6
max_footprint_m: null
tall_windows: false
