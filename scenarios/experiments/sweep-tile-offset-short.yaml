# sweep-tile-offset-short: how much of the kitti-like numbers was the tile-centre prior (testbed
# knob, no paper table). kitti-like tiles used to be centred on the camera up to
# scenario.satellite.center_jitter_m = 2 m away, as KITTI's satmaps are centred on the GPS, so
# always answering the tile centre was already a ~1.6 m median "localizer" (centre loc med in
# results.md). Peer KITTI loaders (HighlyAccurate) shift the satmap by the +-20 m perturbation
# before the model sees it, which removes that prior; kitti-like now does the same (20 m).
# This sweep trains CROSS (full) and the 2D + regression baseline (structure-short's wo-3dga,
# which ignores the initial pose) on tiles up to 2 m (the old default) and 20 m (uniform per
# axis, the new one) from the camera. ONE seed, c2f, with supervision-short's budget: 400
# training steps per run, one torch thread, the first 40 samples of each test split.
# Estimated CPU time on 2 idle cores: 2 x ~3 min generation + 4 runs x ~8 min = ~40 min.
name: sweep-tile-offset-short
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
train_config: scenarios/train/kitti-full.yaml
variants:
  - name: cross_jitter2
    overrides: {model.objective: {kind: ranking}, scenario.satellite.center_jitter_m: 2.0}
  - name: cross_jitter20
    overrides: {model.objective: {kind: ranking}, scenario.satellite.center_jitter_m: 20.0}
  - name: baseline_jitter2
    overrides: {model.objective: {kind: regression, alignment: 2d}, model.matching: {kind: pointwise},
                scenario.satellite.center_jitter_m: 2.0}
  - name: baseline_jitter20
    overrides: {model.objective: {kind: regression, alignment: 2d}, model.matching: {kind: pointwise},
                scenario.satellite.center_jitter_m: 20.0}
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
max_eval_samples: 40
search: c2f
