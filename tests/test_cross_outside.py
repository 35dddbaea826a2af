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


@pytest.mark.parametrize("logit", [None, -1.0e4])
def test_score_hypotheses_equals_align_then_structure_score(logit):
    """The scoring's channels-first path (`target_cosines`, no (B, K, L, N, E) copy) gives the
    scores and gradients of the readable one (`align` then `structure_score`), with nodes
    inside, across the border and outside the tile, and zero-embedding pixels (finite
    gradients, never NaN)."""
    from cross.models.alignment import to_world
    from cross.models.matching import _score_chunk

    g = torch.Generator().manual_seed(3)
    B, K, N, E, S = 2, 7, 5, 3, 16

    def inputs():
        emb = [torch.randn(B, E, S // l, S // l, generator=g) for l in (1, 2, 4, 8)]
        emb[0][:, :, :4, :4] = 0.0                                   # zero vectors
        emb = [e.requires_grad_() for e in emb]
        rel = [torch.randn(B, 1, S // l, S // l, generator=g).requires_grad_() for l in (1, 2, 4, 8)]
        target = SatelliteTarget(emb, rel, torch.zeros(B, 2), torch.full((B,), 1.0), S, logit)
        pts = (torch.randn(B, N, 3, generator=g) * 6).requires_grad_()
        s_g = torch.randn(B, N, E, generator=g).requires_grad_()
        r_g = torch.randn(B, N, generator=g).requires_grad_()
        poses = torch.cat([torch.rand(B, K, 2, generator=g) * 16 - 8,
                           torch.rand(B, K, 1, generator=g) * 6.28], -1)
        return target, pts, s_g, r_g, poses

    state = g.get_state()
    results = []
    for fast in (False, True):
        g.set_state(state)
        target, pts, s_g, r_g, poses = inputs()
        cam_z = torch.full((B,), 1.5)
        if fast:
            m, ml = _score_chunk(pts, s_g, r_g, cam_z, poses, target)
        else:
            m, ml = structure_score(s_g, r_g, *align(target, to_world(pts, poses, cam_z)))
        (m.square().sum() + ml.sin().sum()).backward()
        grads = [t.grad for t in target.emb + target.rel + [pts, s_g, r_g]]
        results.append((m, ml, grads))
    (m0, ml0, g0), (m1, ml1, g1) = results
    torch.testing.assert_close(m1, m0, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(ml1, ml0, rtol=1e-6, atol=1e-7)
    for a, b in zip(g1, g0):
        assert torch.isfinite(a).all()
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
