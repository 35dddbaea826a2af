# ablation: the localization ablation (paper tab:ablation) on vigor-like same-area, the four
# rows of the paper as variants of scenarios/train/vigor-ablation.yaml (docs/ablations.md):
#   baseline  2D-2D point-wise matching + pose regression
#   3dga      + 3D-grounded alignment (point-wise matching, regression)
#   3dga+sam  + structure-aware matching (regression)
#   cross     3D-grounded alignment, structure-aware matching, hypothesis ranking (full CROSS)
# Evaluated with the config's settings (+-180 and 0 deg, c2f and exhaustive) on the first 150
# samples of test_same.
# On the localization recipe (docs/recipe.md): recipe-full's dataset (vigor-like, 2000 samples:
# 1333 train / 133 val / 267 test_same) and schedule (2000 steps), so the `cross` row trains
# exactly as recipe-full's runs and adopts them: `--reuse-runs exp/recipe-full`.
# Runs: 4 variants x 3 seeds = 12, 2000 steps each (9 without the adopted `cross` row).
# Estimated CPU time on 2 cores: ~7 min generation + 9 x ~60 min with two runs sharing them
# (~4.5 h; run seeds as separate experiments to spread them over sessions, then adopt).
name: ablation
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
train_config: scenarios/train/vigor-ablation.yaml
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
max_eval_samples: 150
variants:
  - name: baseline
    overrides: {model.objective: {kind: regression, alignment: 2d}, model.matching: {kind: pointwise}}
  - name: 3dga
    overrides: {model.objective: {kind: regression, alignment: 3d}, model.matching: {kind: pointwise}}
  - name: 3dga+sam
    overrides: {model.objective: {kind: regression, alignment: 3d}, model.matching: {kind: structure}}
  - name: cross
    overrides: {model.objective: {kind: ranking}, model.matching: {kind: structure}}
seeds: [0, 1, 2]
splits: [test_same]
