# sweep-transients: localization vs the share of transient objects (testbed knob, no paper
# table): scenario.transients.probability, the chance that each vehicle differs between the
# satellite and the ground capture, at 0 / 0.5 (the vigor-like default) / 1; one dataset per
# value (train and test alike). CROSS full supervision, c2f evaluation.
# Plots: plots/loc_median_m-vs-probability.png, plots/ori_median_deg-vs-probability.png.
# Datasets: 3 x vigor-like, 600 samples each (400 train / 40 val / 80 test_same / 80 test_cross).
# Runs: 3 values x 2 seeds = 6 (a sweep: 2 seeds), 1000 steps each (scenarios/train/vigor-full.yaml).
# Estimated CPU time on 2 idle cores: 3 x ~4 min generation + 6 x ~16 min = ~1.8 h.
name: sweep-transients
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-full.yaml
grid:
  scenario.transients.probability: [0.0, 0.5, 1.0]
x_key: scenario.transients.probability
seeds: [0, 1]
splits: [test_same, test_cross]
search: c2f
