# sweep-appearance: localization vs the appearance gap between the views (testbed knob). One
# knob, `colour_gap` g, scales the satellite capture's colour shift away from the identity:
# per-channel rgb_gain range 1 + g (default - 1) and rgb_offset range g x default, with the
# default satellite ranges of simworld/render/appearance.py (gain R 0.8-1.0, G 0.85-1.05,
# B 0.9-1.15; offset R 0-0.06, G 0-0.06, B 0.02-0.09), so g = 1 is the vigor-like default
# and g = 0 no colour shift. Sun, haze (ambient) and seasons keep the satellite defaults at
# every g (the whole satellite block is written out because a partial one would fall back to
# the ground view's defaults). One dataset per g. CROSS full supervision, c2f evaluation.
# Plots: plots/loc_median_m-vs-colour_gap.png, plots/ori_median_deg-vs-colour_gap.png.
# Datasets: 4 x vigor-like, 600 samples each (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 4 values x 2 seeds = 8 (a sweep: 2 seeds), 1000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: 4 x ~4 min generation + 8 x ~16 min = ~2.4 h.
name: sweep-appearance
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
variants:
  - name: colour_gap0
    x: 0.0
    overrides:
      scenario.appearance.satellite: &satellite
        sun_azimuth_deg: [0.0, 360.0]
        sun_elevation_deg: [45.0, 80.0]
        sun_intensity: [0.5, 0.8]
        ambient: [0.35, 0.5]
        seasons: [autumn, winter, spring]
        sky_rgb: [0.0, 0.0, 0.0]
        rgb_gain: [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
        rgb_offset: [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
  - name: colour_gap1
    x: 1.0
    overrides:
      scenario.appearance.satellite:
        <<: *satellite
        rgb_gain: [[0.8, 1.0], [0.85, 1.05], [0.9, 1.15]]
        rgb_offset: [[0.0, 0.06], [0.0, 0.06], [0.02, 0.09]]
  - name: colour_gap2
    x: 2.0
    overrides:
      scenario.appearance.satellite:
        <<: *satellite
        rgb_gain: [[0.6, 1.0], [0.7, 1.1], [0.8, 1.3]]
        rgb_offset: [[0.0, 0.12], [0.0, 0.12], [0.04, 0.18]]
  - name: colour_gap3
    x: 3.0
    overrides:
      scenario.appearance.satellite:
        <<: *satellite
        rgb_gain: [[0.4, 1.0], [0.55, 1.15], [0.7, 1.45]]
        rgb_offset: [[0.0, 0.18], [0.0, 0.18], [0.06, 0.27]]
x_key: colour_gap
seeds: [0, 1]
splits: [test_same, test_cross]
search: c2f
