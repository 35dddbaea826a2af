# Tree kind "conifer": hexagonal trunk, 8-sided cone crown; metres.
name: conifer
crown: cone
crown_r_m: [1.6, 2.8]
crown_r_big_m: [2.0, 3.6]
crown_scale: 0.75
crown_h_per_r: [1.6, 2.2]
trunk_r_m: [0.14, 0.26]
trunk_h_m: [0.2, 1.4]
rgb: [0.16, 0.34, 0.12]
