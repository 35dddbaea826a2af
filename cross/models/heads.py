"""Structure head (ground only) and semantic head (both views), shared across scales.

Both are per-pixel MLPs (1x1 convolutions) applied to each DPT level with the same weights.

- `StructureHead`: depth logits over D bins uniform in log depth on [d_min, d_max]; depth =
  softmax(logits) . bins (paper eq. 3); log-variance map clamped to [-c, c].
- `SemanticHead`: E-dim embedding map and a reliability map (logits, used inside softmax).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def mlp(cin: int, cout: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, hidden, 1), nn.ReLU(inplace=True), nn.Conv2d(hidden, cout, 1))


class StructureHead(nn.Module):
    def __init__(self, c: int, bins: int = 64, d_min: float = 1.0, d_max: float = 100.0,
                 logvar_clamp: float = 10.0):
        super().__init__()
        self.depth = mlp(c, bins, c)
        self.unc = mlp(c, 1, c)
        self.logvar_clamp = logvar_clamp
        self.register_buffer("bins", torch.exp(torch.linspace(math.log(d_min), math.log(d_max),
                                                              bins)), persistent=False)

    def forward(self, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, h, w) -> depth (B, 1, h, w) metres, log-variance (B, 1, h, w)."""
        prob = self.depth(feats).softmax(dim=1)
        depth = torch.einsum("bdhw,d->bhw", prob, self.bins)[:, None]
        logvar = self.unc(feats).clamp(-self.logvar_clamp, self.logvar_clamp)
        return depth, logvar


class SemanticHead(nn.Module):
    def __init__(self, c: int, embed_dim: int = 8):
        super().__init__()
        self.sem = mlp(c, embed_dim, c)
        self.rel = mlp(c, 1, c)

    def forward(self, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, h, w) -> embedding (B, E, h, w), reliability logits (B, 1, h, w)."""
        return self.sem(feats), self.rel(feats)
