"""How a model is trained and searched: the objective strategy its config picks.

`Ranking` is the paper's (Sec. 3.4-3.5): ranking losses over pose hypotheses, search of the
hypothesis grid. `Regression` is the ablation of docs/ablations.md: an L1 pose loss on a
soft-argmax (3D alignment) or a weighted-Procrustes (2D alignment) pose. Every model carries
one as `model.objective`; `losses.training_loss` and `inference.localize` call it, so neither
needs to know which variant it runs.
"""

from __future__ import annotations

from typing import Protocol

import torch

from cross.models.config import LossConfig, ModelConfig, SearchConfig
from cross.models.inference import SearchResult, model_score_fn, search
from cross.models.losses import ranking_loss
from cross.models.regression import localize_regression, regression_loss


class Objective(Protocol):
    def loss(self, model, batch: dict, cfg: LossConfig, generator: torch.Generator | None,
             prep) -> dict[str, torch.Tensor]: ...

    def localize(self, model, prep, centre: torch.Tensor, cfg: SearchConfig) -> SearchResult: ...


class Ranking:
    """Hypothesis ranking: the paper's losses and search."""

    def loss(self, model, batch, cfg, generator, prep):
        return ranking_loss(model, batch, cfg, generator, prep)

    def localize(self, model, prep, centre, cfg):
        return search(model_score_fn(model, prep, cfg.chunk_size), centre, cfg)


class Regression:
    """Pose regression (the ablation without ranking)."""

    def loss(self, model, batch, cfg, generator, prep):
        return regression_loss(model, batch, cfg, generator, prep)

    def localize(self, model, prep, centre, cfg):
        return localize_regression(model, prep, centre, cfg)


def objective_of(cfg: ModelConfig) -> Objective:
    return Regression() if cfg.regression else Ranking()
