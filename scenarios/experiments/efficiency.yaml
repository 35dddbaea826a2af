# efficiency: accuracy vs speed (paper tab:efficiency) on vigor-like same-area: CROSS (full
# supervision) trained and evaluated at three ground resolutions, 128x64 (the CPU config),
# 96x48 and 64x32 panoramas (the paper: 1022 / 714 / 504), the satellite tile kept at 128 px;
# each evaluated with exhaustive search (33 x 33 x 64 = 69696 hypotheses) and with
# coarse-to-fine (c2f, 12248) at +-180 deg. The tables' fps column is inference samples per
# second (model + search) on the machine that ran it, so compare it only within one
# results.md; CPU timings on shared cores are noisy.
# On the recipe (docs/recipe.md): the dataset, schedule and evaluation of recipe-full /
# ablation (2000 vigor-like samples, 2000 steps, one torch thread, the first 150 samples of
# test_same), so the 128x64 row trains exactly as the ablation's CROSS row: `--reuse-runs` an
# ablation folder and only its evaluation runs; the two smaller resolutions train here.
# Datasets: vigor-like, 2000 samples (shared with recipe-full, ablation, oracle, robustness).
# Runs: 3 resolutions x 3 seeds = 9, 2000 steps each (scenarios/train/vigor-full.yaml); 6 to
# train when the 128x64 row is reused.
# Estimated CPU time on 2 idle cores: 6 x ~60 min training (smaller images train faster) +
# 9 x ~10 min evaluation.
name: efficiency
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
train_config: scenarios/train/vigor-full.yaml
overrides:
  threads: 1                                       # one thread: two processes share 2 cores
  optim.max_steps: 2000
  eval.settings:
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: exhaustive}
    - {orientation_noise_deg: 180, translation_noise_m: 20, search: c2f}
grid:
  data.ground_size: [[128, 64], [96, 48], [64, 32]]
max_eval_samples: 150
seeds: [0, 1, 2]
splits: [test_same]
