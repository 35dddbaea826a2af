# robustness: robustness to the initial translation noise (paper tab:noise) on vigor-like
# same-area: one CROSS model per seed (full supervision, trained with the +-20 m box),
# evaluated with initial translation noise +-10 / 20 / 30 / 40 m and unknown orientation
# (+-180 deg), with two searches per noise level:
# - exhaustive with 33 steps per axis whatever the box, as the authors' code evaluates (one
#   dense grid, xy always 33 steps; ../shared/notes/cross-reference-code.md), so the step
#   grows with the noise (0.63 / 1.25 / 1.88 / 2.5 m); 33 x 33 x 64 = 69696 hypotheses per
#   sample at every level. docs/claims.md reads these rows (the paper's protocol).
# - c2f, the testbed's search: its coarse 17 x 17 grid spans the box too (1.25 ... 5 m steps).
# No retraining per noise level.
# On the recipe (docs/recipe.md): the dataset, schedule and evaluation of recipe-full /
# ablation (2000 vigor-like samples, 2000 steps, one torch thread, the first 150 samples of
# test_same), so its runs train exactly as the ablation's CROSS row: `--reuse-runs` an
# ablation folder and only the evaluation runs.
# Datasets: vigor-like, 2000 samples (shared with recipe-full, ablation, recipe-weak).
# Runs: 1 setting x 3 seeds = 3, 2000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: 3 x ~80 min training (none when reused) + 3 x ~30 min
# evaluation (the four exhaustive rows ~6 min each).
name: robustness
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
train_config: scenarios/train/vigor-full.yaml
overrides:
  threads: 1                                       # one thread: two processes share 2 cores
  optim.max_steps: 2000
  eval.settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 30, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 40, search: c2f}
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: exhaustive, n_xy: 33}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive, n_xy: 33}
    - {orientation_noise_deg: 180, translation_noise_m: 30, search: exhaustive, n_xy: 33}
    - {orientation_noise_deg: 180, translation_noise_m: 40, search: exhaustive, n_xy: 33}
max_eval_samples: 150
seeds: [0, 1, 2]
splits: [test_same]
