"""The strategies a model's config picks: how it is trained and searched (`Objective`) and how
it scores a pose hypothesis (`Matcher`); cross/models/base.py says where they plug in.

Objectives: `Ranking` is the paper's (Sec. 3.4-3.5): ranking losses over pose hypotheses, search
of the hypothesis grid. `SoftArgmaxRegression` and `ProcrustesRegression` are the ablations of
docs/ablations.md: an L1 pose loss on a soft-argmax pose (3D alignment kept) or on a weighted
Procrustes fit of 2D soft matches (the 2D-2D baseline). Matchers: `StructureMatching` (cosines
at the aligned nodes, reliability softmax) and `PointwiseMatching` (exclusive point-wise
log-probabilities). ModelConfig's tagged `objective` and `matching` configs name them (`kind`).
"""

from __future__ import annotations

from typing import Protocol

import torch

from cross.config import LossConfig, ModelConfig, SearchConfig
from cross.data.batch import Batch
from cross.models.inference import SearchResult, model_score_fn, search
from cross.models.losses import ranking_loss
from cross.models.matching import score_hypotheses, score_hypotheses_pointwise
from cross.models.regression import (
    localize_procrustes, localize_soft_argmax, procrustes_prediction, regression_loss,
    soft_argmax_prediction,
)


class Objective(Protocol):
    ranks: bool
    def loss(self, model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None,
             prep) -> dict[str, torch.Tensor]: ...

    def localize(self, model, prep, centre: torch.Tensor, cfg: SearchConfig) -> SearchResult: ...


class Matcher(Protocol):
    def score(self, model, prep, poses: torch.Tensor, chunk_size: int,
              use_checkpoint: bool) -> tuple[torch.Tensor, torch.Tensor]: ...


class Ranking:
    """Hypothesis ranking: the paper's losses and search."""
    ranks = True   # localize searches hypotheses (the oracle analysis' search-miss rate needs it)

    def loss(self, model, batch, cfg, generator, prep):
        return ranking_loss(model, batch, cfg, generator, prep)

    def localize(self, model, prep, centre, cfg):
        return search(model_score_fn(model, prep, cfg.chunk_size), centre, cfg)


class SoftArgmaxRegression:
    """Pose regression with 3D-grounded alignment: the soft-argmax over a hypothesis grid."""
    ranks = False
    predict = staticmethod(soft_argmax_prediction)   # the regressed pose (training)
    search = staticmethod(localize_soft_argmax)      # the regressed pose (inference)

    def loss(self, model, batch, cfg, generator, prep):
        return regression_loss(model, batch, cfg, generator, prep, self.predict)

    def localize(self, model, prep, centre, cfg):
        return self.search(model, prep, centre, cfg)


class ProcrustesRegression(SoftArgmaxRegression):
    """Pose regression of the 2D-2D baseline: weighted Procrustes of 2D soft matches."""
    predict = staticmethod(procrustes_prediction)
    search = staticmethod(localize_procrustes)


class StructureMatching:
    def score(self, model, prep, poses, chunk_size, use_checkpoint):
        return score_hypotheses(prep.nodes, prep.points_cam, prep.cam_z, prep.target, poses,
                                chunk_size, use_checkpoint)


class PointwiseMatching:
    def score(self, model, prep, poses, chunk_size, use_checkpoint):
        return score_hypotheses_pointwise(prep.nodes, prep.points_cam, prep.cam_z, prep.target,
                                          poses, model.logit_scale(), chunk_size, use_checkpoint)


# The strategies of the tagged configs: `model.objective.kind` / `model.matching.kind`.
OBJECTIVES = {"ranking": lambda c: Ranking(),
              "regression": lambda c: ProcrustesRegression() if c.alignment == "2d"
              else SoftArgmaxRegression()}
MATCHERS = {"structure": StructureMatching, "pointwise": PointwiseMatching}


def objective_of(cfg: ModelConfig) -> Objective:
    return OBJECTIVES[cfg.objective.kind](cfg.objective)


def matcher_of(cfg: ModelConfig) -> Matcher:
    return MATCHERS[cfg.matching.kind]()
