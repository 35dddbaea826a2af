# Tree kind "broadleaf": hexagonal trunk, lumpy squashed-icosahedron crown; metres.
name: broadleaf
crown: icosahedron
crown_r_m: [1.6, 2.8]           # crown radius of street trees
crown_r_big_m: [2.0, 3.6]       # crown radius of park and yard trees
crown_scale: 1.0                # times the drawn radius
crown_h_per_r: [1.4, 1.9]       # vertical crown extent / crown radius
trunk_r_m: [0.14, 0.26]
trunk_h_m: [0.2, 1.4]           # trunk height above the 2.6 m crown clearance
rgb: [0.22, 0.42, 0.14]
