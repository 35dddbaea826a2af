"""How collapsed a run's semantic embeddings are (docs/recipe.md, "recipe-weak's 2-DoF half").

For the first N samples of a split: the mean cosine between the node embeddings of a ground
image, the mean cosine between the cells of each satellite embedding map (one figure per scale),
and how much the score at the true translation varies over a 36-step yaw sweep (mean of max -
min) with the share of samples whose true yaw scores highest. A ranking that waits at chance has
near-parallel embeddings (cosines near 1) and a flat yaw sweep. With --init-seeds, the same
figures for freshly initialised models of the run's config with those seeds (what training
starts from). One JSON line per model.

    python scripts/embed_collapse.py exp/w2-s0/runs/vigor-like/default-seed0 --init-seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch
import torch.nn.functional as F

from cross.data.loader import collate
from cross.evaluation.config import EvalSetting
from cross.evaluation.predict import eval_dataset
from cross.models.inference import model_score_fn
from cross.train.run_folder import build_model, load_run, run_data

N_YAW = 36


def mean_cosine(x: torch.Tensor, dim: int) -> float:
    """Mean pairwise cosine of the vectors along `dim` of x (B, ..., E, ...) within each item:
    node embeddings (B, N, E) with dim -1, embedding maps (B, E, h, w) with dim 1."""
    u = F.normalize(x.movedim(dim, -1).flatten(1, -2), dim=-1)    # (B, M, E)
    return float((u @ u.transpose(1, 2)).mean())


@torch.no_grad()
def collapse(model, batch) -> dict:
    prep = model.prepare(batch)
    score = model_score_fn(model, prep)
    yaws = torch.arange(N_YAW, dtype=batch.pose_true.dtype) * (2 * math.pi / N_YAW)
    hyp = batch.pose_true[:, None].repeat(1, N_YAW, 1)
    hyp[..., 2] = hyp[..., 2] + yaws                 # index 0: the true yaw
    s = score(hyp)                                   # (B, N_YAW)
    return {"node_cos": round(mean_cosine(prep.nodes.emb, -1), 3),
            "sat_cos": [round(mean_cosine(t, 1), 3) for t in prep.target.emb],
            "yaw_range": round(float((s.max(1).values - s.min(1).values).mean()), 4),
            "true_yaw_top": round(float((s.argmax(1) == 0).double().mean()), 3)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("--which", choices=("best", "latest"), default="latest")
    p.add_argument("--split", default="val")
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--init-seeds", type=int, nargs="*", default=[])
    a = p.parse_args()
    torch.set_num_threads(1)
    cfg, model, state, dev = load_run(Path(a.run), a.which)
    setting = EvalSetting(orientation_noise_deg=45, translation_noise_m=20, search="c2f")
    ds = eval_dataset(cfg.data, cfg.eval, Path(run_data(Path(a.run))), a.split, setting, None)
    batch = collate([ds[i] for i in range(min(a.samples, len(ds)))]).to(dev)
    print(json.dumps({"run": a.run, "step": state.get("step"), **collapse(model, batch)}))
    for seed in a.init_seeds:
        fresh = build_model(cfg.model_copy(update={"seed": seed}), dev).eval()
        print(json.dumps({"run": a.run, "init_seed": seed, **collapse(fresh, batch)}))


if __name__ == "__main__":
    main()
