# semantics: stable semantics (paper tab:vigor-segmentation and tab:vigor-semantic) on vigor-like:
# CROSS trained with full vs 2-DoF weak supervision, and without structure-aware matching
# ("wo-sam": exclusive point-wise matching, full supervision; tab:ablation-semantic), each
# compared by the semantics analysis with the same architecture untrained (its rows: trained / untrained; the paper's DINOv3 row
# needs a foundation backbone, the CPU configs use the small CNN). Metrics: cross-view
# segmentation mIoU / accuracy (both views, ground, satellite) from k-means clusters of the
# embeddings, prototype R@1 ground->satellite and satellite->ground, CSS.
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 3 settings x 3 seeds = 9, 1000 steps each (scenarios/train/vigor-{full,weak_2dof}.yaml).
# Estimated CPU time on 2 idle cores: ~4 min generation + 9 x ~18 min (train ~14, eval ~3,
# analysis ~1) = ~2.8 h.
name: semantics
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
    train_config: "scenarios/train/vigor-{supervision}.yaml"
variants:
  - name: full
    overrides: {loss.supervision: full}
  - name: weak_2dof
    overrides: {loss.supervision: weak_2dof}
  - name: wo-sam
    overrides: {loss.supervision: full, model.matching: {kind: pointwise}}
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
analyses: [semantics]
analysis_splits: [test_same, test_cross]
