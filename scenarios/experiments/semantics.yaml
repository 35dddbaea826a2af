# semantics: stable semantics (paper tab:vigor-segmentation and tab:vigor-semantic) on vigor-like:
# CROSS trained with full vs 2-DoF weak supervision, and without structure-aware matching
# ("wo-sam": exclusive point-wise matching, full supervision; tab:ablation-semantic), each
# compared by the semantics analysis with the same architecture untrained (its rows: trained / untrained; the paper's DINOv3 row
# needs a foundation backbone, the CPU configs use the small CNN). Metrics: cross-view
# segmentation mIoU / accuracy (both views, ground, satellite) from k-means clusters of the
# embeddings, prototype R@1 ground->satellite and satellite->ground, CSS.
# On the recipe (docs/recipe.md): the dataset, schedule and evaluation of recipe-full /
# recipe-weak / ablation (2000 vigor-like samples, 2000 steps, one torch thread, the first 150
# samples of each test split), so "full" trains exactly as the ablation's CROSS row and
# "weak_2dof" as recipe-weak's 2-DoF runs: `--reuse-runs` those folders and only wo-sam trains.
# Datasets: vigor-like, 2000 samples (shared with recipe-full, ablation, recipe-weak).
# Runs: 3 settings x 3 seeds = 9, 2000 steps each (scenarios/train/vigor-{full,weak_2dof}.yaml).
# Estimated CPU time on 2 idle cores: 9 x ~80 min training (6 of them reused) + 9 x ~10 min
# evaluation and analysis.
name: semantics
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
    train_config: "scenarios/train/vigor-{supervision}.yaml"
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
max_eval_samples: 150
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
