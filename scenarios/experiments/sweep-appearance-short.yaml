# sweep-appearance-short: sweep-appearance.yaml cut to fit a session on 2 CPU cores: the same
# colour gap 0 / 1 / 2 / 3 (one vigor-like dataset each), but ONE seed, c2f, with supervision-
# short's budget: 400 training steps per run (not 1000), one torch thread, the first 40 samples
# of each test split (and of each analysis).
# Estimated CPU time on 2 idle cores: 4 x ~4 min generation + 4 runs x ~8 min = ~50 min.
name: sweep-appearance-short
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
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 40
