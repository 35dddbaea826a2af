# oracle: which component limits CROSS (testbed only, no paper table): the oracle analysis
# localizes vigor-like same-area samples with parts of the prediction replaced by ground truth
# (rows none / depth / semantics / reliability / all; SPEC metrics and search_miss_rate, the
# share of samples whose true pose outscores the returned one) under the run's first
# evaluation setting (+-180 deg, +-20 m, c2f).
# Datasets: vigor-like, 600 samples (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 1 setting x 2 seeds = 2 (an analysis, not a headline comparison), 1000 steps each
# (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: ~4 min generation + 2 x ~20 min = ~0.8 h.
name: oracle
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
seeds: [0, 1]
splits: [test_same, test_cross]
search: c2f
analyses: [oracle]
analysis_splits: [test_same, test_cross]
