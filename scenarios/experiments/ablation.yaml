# ablation: the localization ablation (paper tab:ablation) on vigor-like same-area, the four
# rows of the paper as variants of scenarios/train/vigor-ablation.yaml (docs/ablations.md):
#   baseline  2D-2D point-wise matching + pose regression
#   3dga      + 3D-grounded alignment (point-wise matching, regression)
#   3dga+sam  + structure-aware matching (regression)
#   cross     3D-grounded alignment, structure-aware matching, hypothesis ranking (full CROSS)
# Evaluated with the config's settings (+-180 and 0 deg, c2f and exhaustive) on test_same.
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same).
# Runs: 4 variants x 3 seeds = 12, 1000 steps each.
# Estimated CPU time on 2 idle cores: ~4 min generation + 12 x ~17 min = ~3.5 h.
name: ablation
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-ablation.yaml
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
