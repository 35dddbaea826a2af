"""Health figures of training, logged in train_log.jsonl (monitoring only: nothing here reaches
the loss, so exact labels may be read).

- `depth_corr`: Pearson correlation of log predicted vs log exact depth over the batch's nodes
  that hit a surface. Near 0 means the structure head has collapsed to a constant depth
  (3D-grounded alignment then cannot place nodes); near 1, depth that follows the scene.
- `depth_ratio`: median of predicted / exact depth over those nodes (1: metric scale right).
- `node_sky`: share of nodes where the exact depth is 0 (sky, nothing hit): such nodes carry no
  evidence for any pose.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch

from cross.models.nodes import Nodes, sample_at_nodes
from cross.train import checkpoint as ckpt


@torch.no_grad()
def depth_health(nodes: Nodes, ground_depth: torch.Tensor | None) -> dict[str, float]:
    """Figures of one batch: nodes (B, N) and the exact depth (B, 1, H, W) (None: no figures)."""
    if ground_depth is None:
        return {}
    true = sample_at_nodes(ground_depth[:, 0], nodes.uv).double()
    pred = nodes.depth.detach().double()
    hit = true > 0
    out = {"node_sky": float((~hit).double().mean())}
    if int(hit.sum()) >= 3:
        lp, lt = pred[hit].clamp_min(1e-6).log(), true[hit].log()
        lp, lt = lp - lp.mean(), lt - lt.mean()
        den = float((lp.square().sum() * lt.square().sum()).sqrt())
        out["depth_corr"] = float((lp * lt).sum()) / den if den > 0 else 0.0
        out["depth_ratio"] = float((pred[hit] / true[hit]).median())
    else:
        out["depth_corr"] = out["depth_ratio"] = math.nan
    return out


def nonfinite_message(step: int, value: float, what: str, run_dir: Path, latest: Path) -> str:
    if latest.is_file():
        kept = f"the last good checkpoint {latest} (step {ckpt.load(latest)['step']}) is kept"
    else:
        kept = f"no checkpoint was written to {run_dir} yet"
    return f"non-finite {what} ({value}) at step {step}: training stopped and {kept}."
