# oracle: which component limits CROSS (testbed only, no paper table): the oracle analysis
# localizes vigor-like same-area samples with parts of the prediction replaced by ground truth
# (rows none / depth / semantics / reliability / all; SPEC metrics and search_miss_rate, the
# share of samples whose true pose outscores the returned one) under the run's first
# evaluation setting (+-180 deg, +-20 m, c2f).
# On the recipe (docs/recipe.md): the dataset, schedule and evaluation of recipe-full /
# ablation (2000 vigor-like samples, 2000 steps, one torch thread, the first 150 samples of
# test_same), so its runs train exactly as the ablation's CROSS row (vigor-ablation.yaml is
# vigor-full.yaml with the CROSS modules written out): `--reuse-runs` an ablation folder and
# only the analysis runs. test_same only, where the ablation's claims are (test_cross would
# double the CPU; add it to splits / analysis_splits to run it).
# Datasets: vigor-like, 2000 samples (shared with recipe-full, ablation, recipe-weak).
# Runs: 1 setting x 2 seeds = 2, 2000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: 2 x ~80 min training (none when reused) + 2 x ~8 min
# analysis (5 c2f localizations of 150 samples).
name: oracle
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 2000
train_config: scenarios/train/vigor-full.yaml
overrides: {threads: 1, optim.max_steps: 2000}     # one thread: two processes share 2 cores
max_eval_samples: 150
seeds: [0, 1]
splits: [test_same]
search: c2f
analyses: [oracle]
analysis_splits: [test_same]
