# robustness: robustness to the initial translation noise (paper tab:noise) on vigor-like
# same-area: one CROSS model per seed (full supervision, trained with the +-20 m box),
# evaluated with initial translation noise +-10 / 20 / 30 / 40 m and unknown orientation
# (+-180 deg) with c2f (its coarse 17 x 17 grid spans the noise box, so its step grows with
# the noise), and with the exhaustive search at a 1.25 m step for +-10 / 20 m (17 / 33 per
# axis), which says whether a loss at a wider box is the search's or the score's. The
# exhaustive +-30 / 40 m rows (49 / 65 per axis: 2.2x / 3.9x the +-20 m row's 69696
# hypotheses per sample, ~1.5 h per seed on 2 cores) are left out. No retraining per noise.
# On the recipe (docs/recipe.md): the dataset, schedule and evaluation of recipe-full /
# ablation (2000 vigor-like samples, 2000 steps, one torch thread, the first 150 samples of
# test_same), so its runs train exactly as the ablation's CROSS row: `--reuse-runs` an
# ablation folder and only the evaluation runs.
# Datasets: vigor-like, 2000 samples (shared with recipe-full, ablation, recipe-weak).
# Runs: 1 setting x 3 seeds = 3, 2000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: 3 x ~80 min training (none when reused) + 3 x ~20 min
# evaluation.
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
    - {orientation_noise_deg: 180, translation_noise_m: 10, search: exhaustive, n_xy: 17}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive, n_xy: 33}
max_eval_samples: 150
seeds: [0, 1, 2]
splits: [test_same]
