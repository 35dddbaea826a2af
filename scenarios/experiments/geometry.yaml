# geometry: transferable geometry (paper tab:kitti-geometry and tab:ablation-geometry) on
# kitti-like: CROSS (hypothesis ranking) vs "w/o HR" (model.objective kind regression: the pose is
# regressed with an L1 loss instead of ranked), both full supervision. The geometry analysis
# localizes the same cross-area query frames against their satellite tiles and, zero-shot,
# against the previous frame of their drive (rows ground_to_satellite / ground_to_ground:
# SPEC metrics, e.g. loc_median_m, ori_median_deg).
# On the recipe (docs/recipe.md): recipe-kitti's dataset, schedule and evaluation (the whole
# kitti-like scenario, 2000 steps, one torch thread, 150 test samples of each split spread
# over it), so "cross" trains exactly as recipe-kitti's runs: `--reuse-runs` that folder and
# only wo-hr trains.
# Datasets: kitti-like, the whole scenario, 4500 samples (shared with recipe-kitti).
# Runs: 2 variants x 3 seeds = 6, 2000 steps each (scenarios/train/kitti-full.yaml).
# Estimated CPU time on 2 idle cores: 6 x ~65 min training (3 of them reused) + 6 x ~10 min
# evaluation and analysis.
name: geometry
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    train_config: scenarios/train/kitti-full.yaml
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
max_eval_samples: 150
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
