# structure: reliable structure (paper tab:kitti-depth and the ablation tab:ablation-structure)
# on kitti-like: CROSS full, CROSS 2-DoF weak, "w/o mono" (full, loss.mono_weight 0: no
# monocular-guided loss) and "w/o 3DGA" (full, model.objective {kind: regression, alignment: 2d} + matching
# {kind: pointwise}: the 2D-2D matching + pose-regression baseline). The depth analysis
# compares the structure head's metric depth with the true depth (rows model /
# model_median_scaled / mono_prior: AbsRel, delta1..3); the simulated mono prior row plays
# the paper's DA3 row.
# On the recipe (docs/recipe.md): recipe-kitti's dataset, schedule and evaluation (the whole
# kitti-like scenario, 2000 steps for every variant, one torch thread, 150 test samples of
# each split spread over it), so "full" trains exactly as recipe-kitti's runs: `--reuse-runs`
# that folder and the other three variants train.
# Datasets: kitti-like, the whole scenario, 4500 samples (shared with recipe-kitti).
# Runs: 4 variants x 3 seeds = 12, 2000 steps each (scenarios/train/kitti-{full,weak_2dof}.yaml).
# Estimated CPU time on 2 idle cores: 12 x ~65 min training (3 of them reused) + 12 x ~10 min
# evaluation and analysis.
name: structure
datasets:
  - name: kitti-like
    scenario: scenarios/kitti-like.yaml
    train_config: "scenarios/train/kitti-{supervision}.yaml"
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
max_eval_samples: 150
variants:
  - name: full
    overrides: {loss.supervision: full}
  - name: weak_2dof
    overrides: {loss.supervision: weak_2dof}
  - name: wo-mono
    overrides: {loss.supervision: full, loss.mono_weight: 0.0}
  - name: wo-3dga
    overrides: {loss.supervision: full, model.objective: {kind: regression, alignment: 2d},
                model.matching: {kind: pointwise}}
seeds: [0, 1, 2]
splits: [test_same, test_cross]
search: c2f
analyses: [depth]
analysis_splits: [test_same, test_cross]
