# sweep-label-noise-short: sweep-label-noise.yaml cut to fit a session on 2 CPU cores: the same
# yaw-label noise 0 / 5 / 10 / 20 deg on vigor-like 2-DoF weak, but ONE seed, c2f, with
# supervision-short's budget: 400 training steps per run (not 1000), one torch thread, the first
# 40 samples of each test split (and of each analysis). The 0 deg run has supervision-short's
# vigor weak_2dof training (seed 0), so `--reuse-runs exp/supervision-short` adopts it.
# Estimated CPU time on 2 idle cores: 3 new runs x ~8 min = ~25 min.
name: sweep-label-noise-short
datasets:
  - name: vigor-like
    scenario: scenarios/vigor-like.yaml
    limit: 600
train_config: scenarios/train/vigor-weak_2dof.yaml
grid:
  data.yaw_label_noise_deg: [0.0, 5.0, 10.0, 20.0]
x_key: data.yaw_label_noise_deg
overrides:
  threads: 1
  optim.max_steps: 400
  eval.val_every: 200
  eval.val_max_samples: 24
seeds: [0]
splits: [test_same, test_cross]
search: c2f
max_eval_samples: 40
