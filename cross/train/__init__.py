"""Training of CROSS (`cross train`): config schema, data order, DDP, checkpoints, the loop.

- `config`       TrainConfig (YAML schema) and the per-setting SearchConfig
- `data`         datasets at training resolution, the deterministic (seed, step) batch order
- `distributed`  torchrun / gloo / NCCL set-up, gradient averaging, 3-DoF weak across ranks
- `checkpoint`   atomic, weights_only-loadable checkpoints; the warm-up + cosine schedule
- `trainer`      `train(cfg, data, out, resume=..., max_steps=...)`
"""
