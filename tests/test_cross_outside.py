"""Nodes the satellite tile cannot see: cosine 0 with their weight kept (authors' zero padding,
`outside_nodes: zero`) or no weight at all (`outside_nodes: drop`). Hand-computed scores."""

from __future__ import annotations

import math

import pytest
import torch

from cross.models.alignment import SatelliteTarget, align
from cross.models.matching import structure_score


def _target(outside_logit):
    """A 4 x 4 tile of 1 m pixels centred on the origin: embedding (1, 0), reliability logit
    0.5 everywhere, at four scales."""
    sizes = (4, 2, 1, 1)
    emb = [torch.tensor([1.0, 0.0]).view(1, 2, 1, 1).expand(1, 2, n, n).clone() for n in sizes]
    rel = [torch.full((1, 1, n, n), 0.5) for n in sizes]
    return SatelliteTarget(emb, rel, torch.zeros(1, 2), torch.ones(1), 4, outside_logit)


@pytest.mark.parametrize("logit", [None, -1.0e4])
def test_outside_nodes_zero_vs_drop_by_hand(logit):
    # node 0 at the tile centre (inside, cosine -1), node 1 50 m east (outside); one hypothesis
    world = torch.tensor([[[[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]]]])          # (B, K, N, 3)
    s_g = torch.tensor([[[-1.0, 0.0], [1.0, 0.0]]])
    r_g = torch.tensor([[1.0, 2.0]])
    s_t, r_t = align(_target(logit), world)                                # (1, 1, 4, 2, 2)
    assert torch.all(s_t[..., 1, :] == 0)                                   # unseen: zero embedding
    m, _ = structure_score(s_g, r_g, s_t, r_t)
    if logit is None:   # softmax over 4 scales x 2 nodes: inside e^(1 + 0.5), outside e^(2 + 0)
        want = -math.exp(1.5) / (math.exp(1.5) + math.exp(2.0))
    else:               # the unseen node has no weight: the score is the inside node's cosine
        want = -1.0
    assert float(m) == pytest.approx(want, rel=1e-5)


def test_model_config_switches_the_target(tiny_train_config):
    from cross.models.cross_model import CrossModel
    cfg = tiny_train_config.model
    assert CrossModel(cfg).outside_logit() is None
    assert CrossModel(cfg.model_copy(update={"outside_nodes": "drop"})).outside_logit() == -1.0e4
