# Procedural texture recipes (simworld/town/textures.py, markings.py, vehicles.car_texture).
facade:                         # one bay by one floor, 64 px square
  window_rgb: [0.16, 0.22, 0.30]
  wall_noise: 0.025             # std of the wall's per-pixel noise
  tall_window_px: [14, 46, 22, 42]   # rows r0, r1, columns c0, c1 (houses)
  wide_window_px: [12, 44, 6, 58]    # offices
  frame_px: 2
  frame_shade: 0.7              # frame = wall x this
  mullion_shade: 0.8
  glass_gradient: [1.15, 0.85]  # brightness from the window's top row to its bottom row
grass_noise: 0.18
road_noise: 0.12                # asphalt
paving_noise: 0.05
paving_joint_shade: 0.75
car_glass_rgb8: [40, 52, 66]
car_tyre_rgb8: [22, 22, 24]
