# Town style "suburb": detached houses on a jittered grid, front yards, street trees.
# Every key of simworld.assets.Style; ranges are [low, high], colours linear RGB.
name: suburb
layout: grid                    # 'grid' or 'radial' (TownConfig.layout 'auto' uses this)
block_m: [62.0, 90.0]           # grid spacing between street centre lines
jitter_m: 5.0                   # node jitter of the grid
local_width_m: [7.0, 8.0]
main_width_m: 12.0              # arterials / ring roads; >= 11 gets parking lanes
p_main: 0.2                     # share of grid lines that are arterials
p_remove: 0.12                  # share of local edges removed (T-junctions, dead ends)
n_culdesac: 0.25                # cul-de-sac stubs per 10^4 m^2
sidewalk_m: 1.8                 # 0 = none
parcel_m2: [450.0, 750.0]       # target parcel area
setback_m: [3.5, 5.5]
floors: [1, 2]
floor_m: 3.0
p_pitched: 0.8
coverage: [0.22, 0.35]          # building footprint / parcel area
p_park: 0.08                    # parcels turned into parks
p_parking: 0.04                 # parcels turned into parking lots
paved_lots: false               # parcels paved (developed) rather than grass
street_tree_m: 14.0             # spacing of street trees (0 = none)
park_tree_m2: 120.0             # park area per tree
yard_tree_p: 0.55               # chance a parcel has a yard tree
tree_mix:                       # assets/trees/<kind>.yaml shares, drawn in this order
  conifer: 0.2
  broadleaf: 0.8
wall_palette:
  - [0.85, 0.80, 0.70]
  - [0.75, 0.82, 0.86]
  - [0.90, 0.88, 0.82]
  - [0.80, 0.70, 0.60]
  - [0.70, 0.78, 0.70]
roof_palette:
  - [0.35, 0.20, 0.15]
  - [0.25, 0.25, 0.28]
  - [0.45, 0.30, 0.22]
  - [0.30, 0.32, 0.36]
grass_rgb: [0.36, 0.56, 0.26]
road_rgb: [0.36, 0.36, 0.37]
developed_rgb: [0.62, 0.60, 0.57]
outline_p: 0.0                  # chance a building fills its parcel outline (city blocks)
max_footprint_m: [22.0, 13.0]   # largest rectangular footprint (long, short); null = no cap
tall_windows: true              # tall (house) or wide (office) windows
