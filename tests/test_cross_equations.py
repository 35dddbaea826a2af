"""CROSS equations against small hand-computed examples (paper eqs. 12-20)."""

import math

import pytest
import torch

from cross.models.losses import downsample_prior, mono_loss, rank_2dof, rank_3dof, rank_full
from cross.models.matching import node_weights, structure_score
from cross.models.nodes import select_nodes

LN2, LN3 = math.log(2.0), math.log(3.0)


def _example():
    # B = 1, K = 1, L = 2 scales, N = 2 nodes, E = 2
    r_g = torch.tensor([[0.0, LN2]])
    r_t = torch.tensor([[[[0.0, 0.0], [LN3, 0.0]]]])
    s_g = torch.tensor([[[1.0, 0.0], [0.0, 1.0]]])
    s_t = torch.tensor([[[[[2.0, 0.0], [1.0, 0.0]],      # scale 0: cos 1, cos 0
                          [[0.0, 3.0], [1.0, 1.0]]]]])   # scale 1: cos 0, cos 1/sqrt 2
    return s_g, r_g, s_t, r_t


def test_node_weights_softmax_over_nodes_and_scales():
    _, r_g, _, r_t = _example()
    w = node_weights(r_g, r_t)
    # exp logits: scale 0 [1, 2], scale 1 [3, 2]; total 8
    expected = torch.tensor([[[[1 / 8, 2 / 8], [3 / 8, 2 / 8]]]])
    torch.testing.assert_close(w, expected)


def test_structure_score_and_per_scale_scores():
    m, ml = structure_score(*_example())
    torch.testing.assert_close(m, torch.tensor([[1 / 8 + (2 / 8) / math.sqrt(2)]]))
    # per scale: softmax over nodes only: [1/3, 2/3] and [3/5, 2/5]
    torch.testing.assert_close(ml, torch.tensor([[[1 / 3, (2 / 5) / math.sqrt(2)]]]))


def test_rank_full_matches_nll():
    m = torch.tensor([[0.5, 0.2, -0.1]])
    loss = rank_full(m, 0, 10.0)                       # tau = 0.1
    expected = -math.log(math.exp(5) / (math.exp(5) + math.exp(2) + math.exp(-1)))
    assert loss.item() == pytest.approx(expected, rel=1e-5)
    # label in the middle of the candidates
    assert rank_full(m, 1, 10.0).item() == pytest.approx(
        math.log(math.exp(3) + 1 + math.exp(-3)), rel=1e-5)


def test_rank_2dof_max_pools_translation():
    m = torch.tensor([[[0.1, 0.4, 0.0], [0.3, 0.2, 0.6]]])  # (B, K_trans = 2, K_yaw = 3)
    # max over translation -> [0.3, 0.4, 0.6]; label = yaw 1
    expected = math.log(math.exp(-1) + 1 + math.exp(2))
    assert rank_2dof(m, 1, 10.0).item() == pytest.approx(expected, rel=1e-5)


def test_rank_3dof_pairs_matrix():
    m = torch.tensor([[[0.9, 0.1], [0.2, 0.5]],
                      [[0.3, 0.0], [0.1, 0.4]]])          # (B_ground, B_sat, K)
    # pooled [[0.9, 0.5], [0.3, 0.4]]: rows i -> label i
    l0, l1 = math.log(1 + math.exp(-4)), math.log(1 + math.exp(-1))
    assert rank_3dof(m, 10.0).item() == pytest.approx((l0 + l1) / 2, rel=1e-5)
    assert rank_3dof(m, 10.0, "sum").item() == pytest.approx(l0 + l1, rel=1e-5)


def test_weak_marginal_pool_sums_the_likelihood():
    """weak_pool 'marginal': log sum_t exp(m / tau) per yaw column (2-DoF) / per pair (3-DoF),
    by hand; as tau -> 0 it tends to the max-pool."""
    m = torch.tensor([[[0.1, 0.4, 0.0], [0.3, 0.2, 0.6]]])  # (B, K_trans = 2, K_yaw = 3)
    col = [math.log(math.exp(1) + math.exp(3)), math.log(math.exp(4) + math.exp(2)),
           math.log(1 + math.exp(6))]                      # tau = 0.1: per yaw column
    expected = -col[1] + math.log(sum(math.exp(c) for c in col))
    assert rank_2dof(m, 1, 10.0, pool="marginal").item() == pytest.approx(expected, rel=1e-5)
    # the marginal likelihood of the true yaw: its share of all hypotheses' exp(m / tau)
    share = (math.exp(4) + math.exp(2)) / sum(math.exp(10 * v) for v in m.flatten().tolist())
    assert expected == pytest.approx(-math.log(share), rel=1e-6)   # m is float32
    assert rank_2dof(m, 1, 1e4, pool="marginal").item() == pytest.approx(
        rank_2dof(m, 1, 1e4).item(), rel=1e-3)
    m3 = torch.tensor([[[0.9, 0.1], [0.2, 0.5]],
                       [[0.3, 0.0], [0.1, 0.4]]])          # (B_ground, B_sat, K)
    lse = lambda *v: math.log(sum(math.exp(10 * x) for x in v))
    l0 = -lse(0.9, 0.1) + math.log(math.exp(lse(0.9, 0.1)) + math.exp(lse(0.2, 0.5)))
    l1 = -lse(0.1, 0.4) + math.log(math.exp(lse(0.3, 0.0)) + math.exp(lse(0.1, 0.4)))
    assert rank_3dof(m3, 10.0, pool="marginal").item() == pytest.approx((l0 + l1) / 2, rel=1e-5)
    with pytest.raises(ValueError, match="weak pool"):
        rank_2dof(m, 1, 10.0, pool="mean")


def test_mono_loss_mu_and_value():
    a = LN2
    depth = torch.tensor([2.0, 4.0, 5.0]).view(1, 1, 1, 3)
    prior = torch.tensor([1.0, 1.0, 0.0]).view(1, 1, 1, 3)  # third pixel: no prior
    logvar = torch.tensor([0.0, LN2, 7.0]).view(1, 1, 1, 3)
    # c = [1, 1/2], g = [a, 2a], mu = (a + a) / 1.5 = 4a/3
    # L = 1 (a - 4a/3)^2 + 1/2 (2a - 4a/3)^2 + (0 + ln 2) = a^2 / 3 + a
    total = a * a / 3 + a
    assert mono_loss(depth, logvar, prior, reduction="sum").item() == pytest.approx(total, rel=1e-5)
    assert mono_loss(depth, logvar, prior).item() == pytest.approx(total / 2, rel=1e-5)
    # arbitrary prior scale does not matter (mu absorbs it)
    assert mono_loss(depth, logvar, 7.0 * prior).item() == pytest.approx(total / 2, rel=1e-5)


def test_downsample_prior_area_and_validity():
    prior = torch.tensor([[1.0, 3.0, 2.0, 0.0], [1.0, 3.0, 2.0, 2.0]]).view(1, 1, 2, 4)
    p, ok = downsample_prior(prior, (1, 2))
    torch.testing.assert_close(p, torch.tensor([[[[2.0, 0.0]]]]))
    assert ok.tolist() == [[[[True, False]]]]


def test_node_selection_nms_border_and_pixel_centres():
    rel = torch.zeros(1, 1, 8, 8)
    rel[0, 0, 2, 3] = 5.0
    rel[0, 0, 2, 4] = 4.0   # suppressed by its neighbour (radius 1)
    rel[0, 0, 5, 5] = 3.0
    rel[0, 0, 0, 0] = 10.0  # border: excluded
    emb = torch.arange(64.0).view(1, 1, 8, 8).repeat(1, 2, 1, 1)
    depth = 1.0 + torch.arange(64.0).view(1, 1, 8, 8)
    nodes = select_nodes([emb], [rel], [depth], (32, 32), num_nodes=2)   # stride 4
    torch.testing.assert_close(nodes.uv, torch.tensor([[[3.5 * 4, 2.5 * 4], [5.5 * 4, 5.5 * 4]]]))
    torch.testing.assert_close(nodes.rel, torch.tensor([[5.0, 3.0]]))
    torch.testing.assert_close(nodes.depth, torch.tensor([[1.0 + 19, 1.0 + 45]]))
    torch.testing.assert_close(nodes.emb[0, :, 0], torch.tensor([19.0, 45.0]))


def test_nms_wraps_on_equirect_maps():
    from cross.models.nodes import nms_peaks
    rel = torch.zeros(1, 1, 5, 8)
    rel[0, 0, 2, 0] = 2.0
    rel[0, 0, 2, 7] = 3.0   # the neighbour of column 0 across the seam
    assert nms_peaks(rel, 1, wrap=False)[0, 0, 2, 0]
    assert not nms_peaks(rel, 1, wrap=True)[0, 0, 2, 0]
    assert nms_peaks(rel, 1, wrap=True)[0, 0, 2, 7]
