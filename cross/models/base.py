"""The model contract: what a localizer needs from a batch, what it returns, its loss and its
search (in the spirit of OrienterNet's `maploc/models/base.py`).

    class MyLocalizer(Localizer):
        def prepare(self, batch) -> Prepared: ...          # features, nodes, points, target
        def score(self, prep, poses, chunk_size, use_checkpoint) -> (m (B, K), m_l (B, K, L))
    model.loss(batch, loss_cfg, generator)                 # {'loss', 'rank', 'mono', ...}
    model.localize(batch, search_cfg)                      # SearchResult: pose (B, 3), score

A batch follows cross/data/batch.py (`check_batch` validates it at `prepare`). How a model is
trained and searched is its `objective` (cross/models/objectives.py: hypothesis ranking, or a
regression ablation), how it scores a hypothesis its `matcher` (structure-aware or point-wise);
both are strategy objects the config picks once (`objectives.objective_of`, `matcher_of`), so
no code branches on config flags. `losses.training_loss` and `inference.localize` are the
functional spellings of `model.loss` and `model.localize`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch
from torch import nn

from cross.config import LossConfig, SearchConfig
from cross.data.batch import Batch
from cross.models.inference import SearchResult
from cross.models.objectives import Matcher, Objective


class Localizer(nn.Module, ABC):
    objective: Objective
    matcher: Matcher

    @abstractmethod
    def prepare(self, batch: Batch):
        """Everything the scores of one batch share (`cross_model.Prepared`); the losses read
        its `nodes` (health figures), `ground` (the monocular loss, with a prior in the batch)
        and `pair` (3-DoF weak supervision)."""

    @abstractmethod
    def logit_scale(self) -> torch.Tensor:
        """1 / tau, the scale of the matching scores in the losses."""

    def score(self, prep, poses: torch.Tensor, chunk_size: int = 2048,
              use_checkpoint: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Matching scores m (B, K) and per-scale m^l (B, K, L) of hypotheses (B, K, 3)."""
        return self.matcher.score(self, prep, poses, chunk_size, use_checkpoint)

    def loss(self, batch: Batch, cfg: LossConfig, generator: torch.Generator | None = None,
             prep=None) -> dict[str, torch.Tensor]:
        """The training objective for one batch: {'loss' (with gradient), 'rank', 'mono',
        'logit_scale'} scalars and 'nodes'."""
        return self.objective.loss(self, batch, cfg, generator, prep)

    @torch.no_grad()
    def localize(self, batch: Batch, cfg: SearchConfig = SearchConfig(),
                 centre: torch.Tensor | None = None, prep=None) -> SearchResult:
        """The pose of every sample, searched around `centre` (default batch.pose_init)."""
        prep = self.prepare(batch) if prep is None else prep
        centre = batch.pose_init if centre is None else centre
        return self.objective.localize(self, prep, centre, cfg)
