# geometry: transferable geometry (paper tab:kitti-geometry and tab:ablation-geometry) on
# kitti-like: CROSS (hypothesis ranking) vs "w/o HR" (model.objective kind regression: the pose is
# regressed with an L1 loss instead of ranked), both full supervision. The geometry analysis
# localizes the same cross-area query frames against their satellite tiles and, zero-shot,
# against the previous frame of their drive (rows ground_to_satellite / ground_to_ground:
# SPEC metrics, e.g. loc_median_m, ori_median_deg).
# Datasets: kitti-like, 600 samples (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 2 variants x 3 seeds = 6, 2000 steps each (scenarios/train/kitti-full.yaml).
# Estimated CPU time on 2 idle cores: ~2 min generation + 6 x ~38 min = ~3.8 h.
name: geometry
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    limit: 600
    train_config: scenarios/train/kitti-full.yaml
variants:
  - name: cross
    overrides: {model.objective: {kind: ranking}}
  - name: wo-hr
    overrides: {model.objective: {kind: regression}}
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
analyses: [geometry]
analysis_splits: [test_cross]
