"""The localization recipe's levers (docs/recipe.md), each against a hand-computed value or an
independent computation: ray-elevation input, depth initialisation, far-node exclusion, the
mono scale anchor, local negatives, the soft target and the trainer's health figures."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from pydantic import ValidationError

from simworld.geometry import EquirectCamera, PinholeCamera, pinhole_intrinsics

from cross.config import HypothesisConfig, LossConfig, ModelConfig
from cross.data.batch import Batch
from cross.models.cross_model import CrossModel
from cross.models.heads import StructureHead, ray_elevation_maps
from cross.models.losses import mono_loss, training_loss
from cross.models.nodes import Nodes, select_nodes
from cross.train.health import depth_health

TINY = dict(num_nodes=32, cnn_width=8, feat_dim=16)


def load_script(name: str):
    """scripts/NAME.py imported as a module (the scripts are not a package)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ray_elevation_of_equirect_rows_and_pinhole_pixels():
    H, W = 16, 32
    maps = ray_elevation_maps(EquirectCamera(W, H), H, W, (1, 4), "cpu", torch.float64)
    assert [tuple(m.shape) for m in maps] == [(1, 2, 16, 32), (1, 2, 4, 8)]
    # row i of stride l: v = (i + 0.5) l, elevation = pi (1/2 - v / H), the same in every column
    for m, l in zip(maps, (1, 4)):
        v = (torch.arange(H // l, dtype=torch.float64) + 0.5) * l
        e = math.pi * (0.5 - v / H)
        torch.testing.assert_close(m[0, 0, :, 5], torch.sin(e))
        torch.testing.assert_close(m[0, 1, :, 5], torch.cos(e))
    K = torch.from_numpy(pinhole_intrinsics(W, H, 90.0))[None]
    pin = ray_elevation_maps(PinholeCamera(W, H, K), H, W, (2,), "cpu", torch.float64)[0]
    # pixel (row 1, col 3) of stride 2 sits at (u, v) = (7, 3); ray (u - cx, v - cy, f)
    f, cx, cy = float(K[0, 0, 0]), W / 2, H / 2
    x, y = 7 - cx, 3 - cy
    assert float(pin[0, 0, 1, 3]) == pytest.approx(-y / math.sqrt(x * x + y * y + f * f))
    assert float(pin[0, 0].min()) < 0 < float(pin[0, 0].max())


def test_structure_head_reads_rays_only_when_configured():
    torch.manual_seed(0)
    head = StructureHead(8, bins=16, ray_input=True)
    feats = torch.zeros(2, 8, 4, 8)     # no image evidence at all: only the rays differ
    rays = ray_elevation_maps(EquirectCamera(8, 4), 4, 8, (1,), "cpu")[0]
    depth, _ = head(feats, rays)
    assert depth[0, 0, 0, 0] != depth[0, 0, -1, 0]              # rows differ through the rays
    torch.testing.assert_close(depth[:, :, :, 0], depth[:, :, :, 5])
    with pytest.raises(ValueError, match="ray"):
        head(feats)


@pytest.mark.parametrize("d0", [3.0, 8.0, 30.0])
def test_depth_init_starts_near_the_configured_depth(d0):
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY, depth_init_m=d0))
    g = model.ground_maps(torch.rand(1, 3, 32, 64))
    med = float(g.depth[0].detach().median())
    # a log-normal of sigma 0.5 around d0 has mean d0 exp(0.125); the MLP adds small noise
    assert med == pytest.approx(d0 * math.exp(0.125), rel=0.1)
    with pytest.raises(ValidationError, match="depth_init_m"):
        ModelConfig(depth_init_m=200.0)


def test_embed_zero_bias_zeroes_only_the_semantic_biases():
    torch.manual_seed(0)
    plain = CrossModel(ModelConfig(**TINY))
    torch.manual_seed(0)
    zero = CrossModel(ModelConfig(**TINY, embed_zero_bias=True))
    a, b = plain.state_dict(), zero.state_dict()
    zeroed = {"semantic.sem.0.bias", "semantic.sem.2.bias"}
    for k in a:
        if k in zeroed:
            assert not torch.equal(a[k], b[k]) and torch.count_nonzero(b[k]) == 0, k
        else:   # the same random draws otherwise: zeroing consumes none
            assert torch.equal(a[k], b[k]), k


def test_embed_center_removes_each_maps_mean_embedding():
    torch.manual_seed(0)
    plain = CrossModel(ModelConfig(**TINY))
    torch.manual_seed(0)
    centred = CrossModel(ModelConfig(**TINY, embed_center=True))
    assert all(torch.equal(a, b) for a, b in zip(plain.state_dict().values(),
                                                 centred.state_dict().values()))
    sat = torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    (emb_p, rel_p), (emb_c, rel_c) = plain.satellite_maps(sat), centred.satellite_maps(sat)
    for p, c in zip(emb_p, emb_c):   # every scale, every image: the plain map minus its mean
        assert torch.allclose(c.mean(dim=(-2, -1)), torch.zeros(2, c.shape[1]), atol=1e-6)
        assert torch.allclose(c, p - p.mean(dim=(-2, -1), keepdim=True), atol=1e-6)
    assert all(torch.equal(a, b) for a, b in zip(rel_p, rel_c))   # reliabilities untouched


def test_far_nodes_are_picked_last():
    rel = torch.zeros(1, 1, 8, 8)
    rel[0, 0, 2, 2] = 9.0   # the most reliable peak, but far
    rel[0, 0, 5, 5] = 3.0
    rel[0, 0, 2, 5] = 2.0
    emb = torch.zeros(1, 2, 8, 8)
    depth = torch.full((1, 1, 8, 8), 5.0)
    far = torch.zeros(1, 1, 8, 8, dtype=torch.bool)
    far[0, 0, 2, 2] = True
    plain = select_nodes([emb], [rel], [depth], (8, 8), 2)
    assert plain.uv[0, 0].tolist() == [2.5, 2.5]
    nodes = select_nodes([emb], [rel], [depth], (8, 8), 2, far_maps=[far])
    assert nodes.uv[0].tolist() == [[5.5, 5.5], [5.5, 2.5]]
    everything_far = select_nodes([emb], [rel], [depth], (8, 8), 1, far_maps=[far | True])
    assert everything_far.uv[0, 0].tolist() == [2.5, 2.5]   # still N nodes, best first


def test_model_node_range_uses_horizontal_range_of_predicted_depth():
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY, depth_init_m=20.0, node_max_range_m=10.0))
    batch = Batch(ground=torch.rand(1, 3, 32, 64), ground_camera=EquirectCamera(64, 32),
                 cam_height=torch.tensor([2.0]), sat=torch.rand(1, 3, 64, 64),
                 sat_center=torch.zeros(1, 2), sat_mpp=torch.tensor([0.5]),
                 pose_init=torch.zeros(1, 3))
    prep = model.prepare(batch)
    # depth ~ 23 m everywhere: d cos(e) <= 10 m only at steep rays, |e| >= acos(10 / d)
    H = 32
    e = math.pi * (0.5 - prep.nodes.uv[0, :, 1] / H)
    horizontal = prep.nodes.depth[0].detach() * torch.cos(e)
    assert bool((horizontal <= 10.0).all())


def test_mono_scale_anchor_adds_beta_mu_squared_per_pixel():
    LN2 = math.log(2.0)
    depth = torch.tensor([2.0, 4.0, 5.0]).view(1, 1, 1, 3)
    prior = torch.tensor([1.0, 1.0, 0.0]).view(1, 1, 1, 3)
    logvar = torch.tensor([0.0, LN2, 7.0]).view(1, 1, 1, 3)
    base = mono_loss(depth, logvar, prior, reduction="sum")
    mu = 4 * LN2 / 3                                    # as in test_mono_loss_mu_and_value
    anchored = mono_loss(depth, logvar, prior, reduction="sum", scale_weight=0.5)
    assert float(anchored - base) == pytest.approx(0.5 * 2 * mu * mu, rel=1e-5)
    mean = mono_loss(depth, logvar, prior, scale_weight=0.5) - mono_loss(depth, logvar, prior)
    assert float(mean) == pytest.approx(0.5 * mu * mu, rel=1e-5)
    # the anchor is what breaks the scale invariance: a prior 7x off now costs more
    off = mono_loss(depth, logvar, 7.0 * prior, scale_weight=0.5)
    assert float(off) > float(mono_loss(depth, logvar, prior, scale_weight=0.5))


def test_local_negatives_sit_near_the_truth_and_need_full_supervision():
    from cross.models.losses import local_hypotheses
    h = HypothesisConfig(n_xy=3, n_yaw=3, n_local=500, local_xy_m=2.0, local_yaw_deg=10.0)
    centre = torch.tensor([[10.0, -5.0, 3.0]])
    loc = local_hypotheses(centre, h, torch.Generator().manual_seed(0))
    assert loc.shape == (1, 500, 3)
    d = loc - centre
    assert float(d[..., :2].abs().max()) <= 2.0 and float(d[..., :2].abs().max()) > 1.8
    dyaw = torch.remainder(d[..., 2] + math.pi, 2 * math.pi) - math.pi
    assert float(dyaw.abs().max()) <= math.radians(10.0) + 1e-6
    from cross.train.config import TrainConfig
    with pytest.raises(ValidationError, match="n_local"):
        TrainConfig(loss={"supervision": "weak_2dof", "hypotheses": {"n_local": 8}})


def _tiny_model_and_batch():
    """A tiny CROSS (seeded) and a random 2-sample panorama batch with the truth at the origin."""
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY))
    g = torch.Generator().manual_seed(0)
    B, H, W = 2, 32, 64
    b = Batch(ground=torch.rand(B, 3, H, W, generator=g), ground_camera=EquirectCamera(W, H),
             cam_height=torch.full((B,), 1.6), sat=torch.rand(B, 3, 64, 64, generator=g),
             sat_center=torch.zeros(B, 2), sat_mpp=torch.full((B,), 0.5),
             pose_true=torch.zeros(B, 3), pose_init=torch.zeros(B, 3))
    return model, b


def test_local_negatives_enter_the_full_ranking_loss():
    model, b = _tiny_model_and_batch()
    base = HypothesisConfig(n_xy=3, n_yaw=3, max_xy_m=6.0)
    plain = training_loss(model, b, LossConfig(hypotheses=base, mono_weight=0))
    more = training_loss(model, b, LossConfig(
        hypotheses=base.model_copy(update={"n_local": 40}), mono_weight=0),
        torch.Generator().manual_seed(1))
    # more candidates: the cross-entropy of the same label can only grow
    assert float(more["rank"]) > float(plain["rank"])


def test_soft_target_is_a_gaussian_in_distance_to_the_truth_by_hand():
    from cross.models.losses import rank_full, soft_targets
    truth = torch.tensor([[1.0, 2.0, math.pi - 0.05]])
    # the truth; 1 m off; 2 m off; 0.1 rad off across the +-pi seam (yaw distance wraps)
    poses = torch.tensor([[[1.0, 2.0, math.pi - 0.05], [1.0, 3.0, math.pi - 0.05],
                           [3.0, 2.0, math.pi - 0.05], [1.0, 2.0, -math.pi + 0.05]]])
    q = soft_targets(poses, truth, sigma_xy_m=1.0, sigma_yaw_rad=0.1)
    logq = torch.tensor([0.0, -0.5, -2.0, -0.5])
    torch.testing.assert_close(q, (logq.exp() / logq.exp().sum())[None])
    # the loss is the cross-entropy -sum q log softmax(scale m)
    m = torch.tensor([[0.5, 0.2, -0.1, 0.3]])
    expected = -(q * torch.log_softmax(10.0 * m, -1)).sum()
    assert float(rank_full(m, 0, 10.0, soft=q)) == pytest.approx(float(expected), rel=1e-6)
    # a vanishing width is the one-hot truth (the paper's loss)
    q0 = soft_targets(poses, truth, sigma_xy_m=1e-3, sigma_yaw_rad=1e-3)
    assert float(rank_full(m, 0, 10.0, soft=q0)) == pytest.approx(float(rank_full(m, 0, 10.0)),
                                                                   rel=1e-6)


def test_soft_target_config_needs_both_widths_and_full_supervision():
    assert not LossConfig().soft_target
    assert LossConfig(soft_target_xy_m=1.0, soft_target_yaw_deg=4.0).soft_target
    with pytest.raises(ValidationError, match="soft_target_yaw_deg"):
        LossConfig(soft_target_xy_m=1.0)
    with pytest.raises(ValidationError, match="supervision 'full'"):
        LossConfig(supervision="weak_2dof", soft_target_xy_m=1.0, soft_target_yaw_deg=4.0)


def test_soft_target_changes_the_full_ranking_loss_only_by_its_target():
    model, b = _tiny_model_and_batch()
    h = HypothesisConfig(n_xy=3, n_yaw=3, max_xy_m=6.0)
    hard = training_loss(model, b, LossConfig(hypotheses=h, mono_weight=0))
    tiny = training_loss(model, b, LossConfig(hypotheses=h, mono_weight=0,
                                              soft_target_xy_m=1e-3, soft_target_yaw_deg=1e-3))
    wide = training_loss(model, b, LossConfig(hypotheses=h, mono_weight=0,
                                              soft_target_xy_m=10.0, soft_target_yaw_deg=90.0))
    assert float(tiny["rank"]) == pytest.approx(float(hard["rank"]), rel=1e-5)
    assert float(wide["rank"]) != pytest.approx(float(hard["rank"]), rel=1e-3)


def test_depth_health_figures_by_hand():
    uv = torch.tensor([[[0.5, 0.5], [1.5, 0.5], [0.5, 1.5], [1.5, 1.5]]])
    true = torch.tensor([[[[2.0, 4.0], [8.0, 0.0]]]])          # the last node sees sky
    nodes = Nodes(uv, torch.zeros(1, 4, 2), torch.zeros(1, 4), torch.tensor([[3.0, 6.0, 12.0, 50.0]]),
                  torch.zeros(4, dtype=torch.long))
    h = depth_health(nodes, true)
    assert h["node_sky"] == 0.25
    assert h["depth_corr"] == pytest.approx(1.0)               # 1.5x the truth: perfectly ranked
    assert h["depth_ratio"] == pytest.approx(1.5)
    assert depth_health(nodes, None) == {}


def test_score_basin_script_on_a_trained_run(tiny_run, tmp_path):
    """scripts/score_basin.py (docs/recipe.md's basin table and figure) on the tiny run: zero
    offset changes nothing, the found share agrees with a plain evaluation, and the figure is
    written."""
    import json
    mod = load_script("score_basin")
    row = mod.basin(tiny_run, "test_same", 4)
    assert 1 <= row["n"] <= 4 and row["xy_m"][0] == 0 and row["yaw_deg"][0] == 0
    assert row["d_score_xy"][0] == pytest.approx(0.0, abs=1e-6)
    assert row["d_score_yaw"][0] == pytest.approx(0.0, abs=1e-6)
    assert len(row["d_score_xy"]) == len(mod.XY_M) and len(row["d_score_yaw"]) == len(mod.YAW_DEG)
    assert 0.0 <= row["found"] <= 1.0
    for k in ("truth_beats_training_grid", "truth_beats_dense_far"):
        assert 0.0 <= row[k] <= 1.0
    out = tmp_path / "b.jsonl"
    out.write_text(json.dumps(row) + "\n")
    mod.plot([row], tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_embed_collapse_script_on_a_trained_run(tiny_run):
    """scripts/embed_collapse.py (docs/recipe.md's collapse figures): the mean cosine against
    hand-computed values, and the figures of the tiny run and of a fresh model."""
    from pathlib import Path

    from cross.data.loader import collate
    from cross.evaluation.config import EvalSetting
    from cross.evaluation.predict import eval_dataset
    from cross.train.run_folder import build_model, load_run, run_data
    mod = load_script("embed_collapse")
    e = torch.tensor([[[1.0, 0.0], [0.0, 3.0]]])               # (1, N=2, E=2): orthogonal
    assert mod.mean_cosine(e, -1) == pytest.approx(0.5)        # (1 + 0 + 0 + 1) / 4
    assert mod.mean_cosine(e.transpose(1, 2)[..., None], 1) == pytest.approx(0.5)
    par = torch.tensor([[[1.0, 2.0], [2.0, 4.0], [0.5, 1.0]]])
    assert mod.mean_cosine(par, -1) == pytest.approx(1.0)
    cfg, model, _, _ = load_run(tiny_run, "best")
    ds = eval_dataset(cfg.data, cfg.eval, Path(run_data(tiny_run)), "val",
                      EvalSetting(orientation_noise_deg=45, translation_noise_m=10), None)
    batch = collate([ds[i] for i in range(2)])
    for m in (model, build_model(cfg, torch.device("cpu")).eval()):
        row = mod.collapse(m, batch)
        assert len(row["sat_cos"]) == len(model.prepare(batch).target.emb)
        assert all(-1 <= c <= 1 for c in row["sat_cos"] + [row["node_cos"]])
        assert row["yaw_range"] >= 0 and row["true_yaw_top"] in (0.0, 0.5, 1.0)


def test_jittered_grid_shifts_each_sample_by_at_most_half_a_step_keeping_the_truth():
    from cross.models.hypotheses import centre_index, grid_hypotheses
    from cross.models.losses import jittered_grid
    h = HypothesisConfig(n_xy=5, n_yaw=8, max_xy_m=10.0, max_yaw_deg=180.0)
    centre = torch.tensor([[1.0, 2.0, 0.3], [5.0, -3.0, 3.0], [0.0, 0.0, 0.0]])
    plain = grid_hypotheses(centre, 5, 8, 10.0, math.pi)
    # off: the fixed grid, no draw needed
    torch.testing.assert_close(jittered_grid(centre, h, None), plain)
    jit = h.model_copy(update={"jitter_xy": True})
    a = jittered_grid(centre, jit, torch.Generator().manual_seed(3))
    b = jittered_grid(centre, jit, torch.Generator().manual_seed(3))
    torch.testing.assert_close(a, b)                      # seeded: reproducible
    k = centre_index(5, 8)
    torch.testing.assert_close(a[:, k], centre)           # the label is the exact truth
    column = slice(k - 8 // 2, k - 8 // 2 + 8)            # the truth's turns in place: exact
    torch.testing.assert_close(a[:, column], plain[:, column])
    shift = a - plain                                     # one shift per sample, every other cell
    others = torch.ones(a.shape[1], dtype=torch.bool)
    others[column] = False
    torch.testing.assert_close(shift[:, others], shift[:, :1].expand(-1, int(others.sum()), -1))
    assert float(shift[..., :2].abs().max()) <= 2.5 + 1e-5        # half the 5 m step
    assert float(shift[..., :2].abs().max()) > 0.1
    torch.testing.assert_close(shift[..., 2], torch.zeros_like(shift[..., 2]))   # yaw untouched
    both = jittered_grid(centre, h.model_copy(update={"jitter_xy": True, "jitter_yaw": True}),
                         torch.Generator().manual_seed(3))
    dyaw = torch.remainder(both[:, 0, 2] - plain[:, 0, 2] + math.pi, 2 * math.pi) - math.pi
    assert float(dyaw.abs().max()) <= math.radians(22.5) + 1e-6 and float(dyaw.abs().max()) > 0
    from cross.train.config import TrainConfig
    TrainConfig(loss={"supervision": "weak_2dof", "hypotheses": {"jitter_xy": True}})
    for bad in ({"supervision": "weak_2dof", "hypotheses": {"jitter_yaw": True}},   # the label
                {"supervision": "weak_3dof", "hypotheses": {"jitter_xy": True}},
                {"hypotheses": {"mode": "random", "jitter_xy": True}}):
        with pytest.raises(ValidationError, match="jitter"):
            TrainConfig(loss=bad)


def test_weak_2dof_translation_grid_jitters_around_the_noisy_translation():
    """jitter_xy under 2-DoF weak supervision: every translation of a sample moves by one
    shift within +-half a step, the yaw candidates (the label's column) stay, and the ranking
    loss reads the shifted grid reproducibly."""
    from cross.models.losses import translation_yaw_hypotheses
    h = HypothesisConfig(n_xy=5, n_yaw=9, max_xy_m=10.0, max_yaw_deg=180.0)
    centre = torch.tensor([[1.0, 2.0, 0.3], [5.0, -3.0, 3.0], [0.0, 0.0, -1.0]])
    plain = translation_yaw_hypotheses(centre, h, None)                   # (3, 25, 9, 3)
    jit = h.model_copy(update={"jitter_xy": True})
    a = translation_yaw_hypotheses(centre, jit, torch.Generator().manual_seed(4))
    torch.testing.assert_close(a, translation_yaw_hypotheses(centre, jit,
                                                             torch.Generator().manual_seed(4)))
    shift = (a - plain)[..., :2]
    torch.testing.assert_close(shift, shift[:, :1, :1].expand_as(shift))   # one shift per sample
    assert 0.1 < float(shift.abs().max()) <= 2.5 + 1e-5                      # half the 5 m step
    torch.testing.assert_close(a[..., 2], plain[..., 2])                     # yaws untouched
    with pytest.raises(ValueError, match="jittered grid needs a seeded"):
        translation_yaw_hypotheses(centre, jit, None)
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.0]]))
    base = HypothesisConfig(n_xy=3, n_yaw=3, max_xy_m=6.0)
    loss = lambda hyp, g=None: float(training_loss(model, b, LossConfig(
        supervision="weak_2dof", hypotheses=hyp, mono_weight=0), g)["rank"])
    jl = base.model_copy(update={"jitter_xy": True})
    one, again = loss(jl, torch.Generator().manual_seed(1)), loss(jl, torch.Generator().manual_seed(1))
    assert one == again and one != pytest.approx(loss(base), rel=1e-5)


def test_jittered_grid_enters_the_full_ranking_loss_reproducibly():
    model, b = _tiny_model_and_batch()
    base = HypothesisConfig(n_xy=3, n_yaw=3, max_xy_m=6.0)
    jit = LossConfig(hypotheses=base.model_copy(update={"jitter_xy": True}), mono_weight=0)
    plain = training_loss(model, b, LossConfig(hypotheses=base, mono_weight=0))
    one = training_loss(model, b, jit, torch.Generator().manual_seed(1))
    again = training_loss(model, b, jit, torch.Generator().manual_seed(1))
    assert float(one["rank"]) == float(again["rank"])
    assert float(one["rank"]) != pytest.approx(float(plain["rank"]), rel=1e-4)
    with pytest.raises(ValueError, match="jittered grid needs a seeded"):
        training_loss(model, b, jit)


def test_turn_negatives_sit_near_the_quarter_turns_of_the_truth():
    from cross.models.losses import local_hypotheses
    h = HypothesisConfig(n_xy=3, n_yaw=3, n_local=10, n_local_turns=50, local_xy_m=2.0,
                         local_yaw_deg=10.0)
    centre = torch.tensor([[10.0, -5.0, 3.0], [0.0, 1.0, -0.5]])
    loc = local_hypotheses(centre, h, torch.Generator().manual_seed(0))
    assert loc.shape == (2, 10 + 3 * 50, 3)
    d = loc - centre[:, None]
    assert float(d[..., :2].abs().max()) <= 2.0
    dyaw = torch.remainder(d[..., 2] + math.pi, 2 * math.pi) - math.pi
    assert float(dyaw[:, :10].abs().max()) <= math.radians(10.0) + 1e-6
    for k, turn in enumerate((math.pi / 2, math.pi, -math.pi / 2)):
        block = dyaw[:, 10 + 50 * k: 10 + 50 * (k + 1)]
        off = torch.remainder(block - turn + math.pi, 2 * math.pi) - math.pi
        assert float(off.abs().max()) <= math.radians(10.0) + 1e-5
    # the first n_local draws are those without turns (same generator seed)
    plain = local_hypotheses(centre, h.model_copy(update={"n_local_turns": 0}),
                             torch.Generator().manual_seed(0))
    torch.testing.assert_close(loc[:, :10], plain)
    from cross.train.config import TrainConfig
    with pytest.raises(ValidationError, match="n_local_turns"):
        TrainConfig(loss={"supervision": "weak_2dof", "hypotheses": {"n_local_turns": 8}})


def test_weak_xy_warmup_ranks_the_yaw_columns_at_the_noisy_translation():
    """weak_xy_warmup_steps: before step N the 2-DoF ranking scores the noisy translation alone,
    i.e. -log softmax over the yaw columns of (x~, y~, yaw* + k step), computed here by hand
    from model.score; from step N on the configured grid is back."""
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import yaw_offsets
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    cfg = LossConfig(supervision="weak_2dof", hypotheses=base, mono_weight=0,
                     weak_xy_warmup_steps=2)
    assert cfg.at_step(0).hypotheses.n_xy == 1 and cfg.at_step(1).hypotheses.n_xy == 1
    assert cfg.at_step(2) == cfg and cfg.at_step(2).hypotheses.n_xy == 3
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    got = float(training_loss(model, b, cfg.at_step(0))["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_2dof"), cfg)
        yaw = b.pose_true[:, 2:] + yaw_offsets(4, math.pi)[None]              # (B, 4)
        B = yaw.shape[0]
        poses = torch.cat([b.pose_init[:, None, :2].expand(B, 4, 2), yaw[..., None]], -1)
        poses[..., 2] = torch.atan2(torch.sin(poses[..., 2]), torch.cos(poses[..., 2]))
        m, _ = model.score(prep, poses)
        logits = m * model.logit_scale()
        want = float((torch.logsumexp(logits, 1) - logits[:, 2]).mean())    # label: offset 0
    assert got == pytest.approx(want, rel=1e-5)
    assert got != pytest.approx(float(training_loss(model, b, cfg.at_step(2))["rank"]), rel=1e-4)
    for bad in ({"supervision": "full"}, {"hypotheses": {"mode": "random"}}):
        with pytest.raises(ValidationError, match="weak_xy_warmup_steps"):
            LossConfig(**{"supervision": "weak_2dof", "weak_xy_warmup_steps": 5, **bad})


def test_weak_refine_max_pools_over_a_coarse_to_fine_search_of_each_pair():
    """weak_refine_levels: m_ij of the 3-DoF loss is the max of model.score over every
    hypothesis a coarse-to-fine search (coarse level = the training grid) visits, by hand from
    search_c2f; that max is >= the grid's own max-pool; the 2-DoF column maxima likewise (the
    yaw of each column fixed); and the gradient reaches the model."""
    from cross.models.inference import search_c2f
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses, yaw_offsets
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    B = b.pose_init.shape[0]
    scale = model.logit_scale().detach()

    cfg3 = LossConfig(supervision="weak_3dof", hypotheses=base, mono_weight=0,
                      weak_refine_levels=2, weak_refine_topk=2)
    got = training_loss(model, b, cfg3)
    got["loss"].backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.parameters())
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_3dof"), cfg3)
        gi = torch.arange(B).repeat_interleave(B)
        tj = torch.arange(B).repeat(B)
        pairs = prep.pair(gi, tj)
        fn = lambda p: model.score(pairs, p)[0]
        res = search_c2f(fn, b.pose_init[tj], 6.0, math.pi, 3, 4, 5, 5, 2, 2, peaks=True)
        refined = res.scores.max(1).values.view(B, B)
        grid = fn(grid_hypotheses(b.pose_init[tj], 3, 4, 6.0, math.pi)).max(1).values.view(B, B)
        assert res.scores.shape[1] == 36 + 2 * 2 * 125        # coarse + 2 levels x top-2 x 5^3
        assert (refined >= grid - 1e-6).all() and (refined > grid + 1e-6).any()
        logits = refined * scale
        want = float((torch.logsumexp(logits, 1) - logits.diagonal()).mean())
    assert float(got["rank"]) == pytest.approx(want, rel=1e-5)

    cfg2 = LossConfig(supervision="weak_2dof", hypotheses=base, mono_weight=0,
                      weak_refine_levels=1)
    got = float(training_loss(model, b, cfg2)["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_2dof"), cfg2)
        yaw = b.pose_true[:, 2:] + yaw_offsets(4, math.pi)[None]              # (B, 4)
        cols = torch.cat([b.pose_init[:, None, :2].expand(B, 4, 2), yaw[..., None]], -1)
        cols[..., 2] = torch.atan2(torch.sin(cols[..., 2]), torch.cos(cols[..., 2]))
        rows = torch.arange(B).repeat_interleave(4)
        pairs = prep.pair(rows, rows)
        res = search_c2f(lambda p: model.score(pairs, p)[0], cols.reshape(-1, 3), 6.0, 0.0,
                         3, 1, 5, 5, 1, 2, peaks=True)
        assert torch.allclose(res.hypotheses[..., 2], cols.reshape(-1, 1, 3)[..., 2])
        logits = res.scores.max(1).values.view(B, 4) * scale
        want = float((torch.logsumexp(logits, 1) - logits[:, 2]).mean())    # label: offset 0
    assert got == pytest.approx(want, rel=1e-5)
    for bad in ({"supervision": "full"}, {"hypotheses": {"mode": "random"}},
                {"supervision": "weak_2dof", "hypotheses": {"jitter_xy": True}}):
        with pytest.raises(ValidationError, match="weak_refine_levels"):
            LossConfig(**{"supervision": "weak_3dof", "weak_refine_levels": 1, **bad})


def test_mirrored_tile_reads_at_the_mirrored_world_point_what_the_tile_reads():
    """SatelliteTarget.mirrored + mirror_pose: a world point x mirrored to 2 cx - x lands at
    pixel S - u of the mirrored tile, whose (bilinearly sampled) maps there equal the tile's
    at the point itself, on every scale; the mirror of the mirror is the pose again."""
    from cross.models.alignment import SatelliteTarget, sample_maps
    from cross.models.hypotheses import mirror_pose
    g = torch.Generator().manual_seed(3)
    B, S = 2, 64
    emb = [torch.rand(B, 4, S // l, S // l, generator=g) for l in (1, 2, 4, 8)]
    rel = [torch.rand(B, 1, S // l, S // l, generator=g) for l in (1, 2, 4, 8)]
    t = SatelliteTarget(emb, rel, torch.tensor([[10.0, -5.0], [0.0, 3.0]]), torch.tensor([0.5, 0.4]), S)
    mt = t.mirrored()
    pts = torch.cat([(torch.rand(B, 1, 7, 2, generator=g) - 0.5) * 20 + t.center[:, None, None],
                     torch.zeros(B, 1, 7, 1)], -1)                                 # (B, 1, N, 3)
    mpts = pts.clone()
    mpts[..., 0] = 2 * t.center[:, None, None, 0] - pts[..., 0]
    uv, inside = t.project(pts)
    muv, minside = mt.project(mpts)
    assert inside.all() and minside.all()
    assert torch.allclose(muv[..., 0], S - uv[..., 0], atol=1e-4)
    assert torch.allclose(muv[..., 1], uv[..., 1], atol=1e-4)
    for a, b in zip(sample_maps(t.emb + t.rel, uv[:, 0], S, S), sample_maps(mt.emb + mt.rel, muv[:, 0], S, S)):
        assert torch.allclose(a, b, atol=1e-5)
    pose = torch.tensor([[12.0, -4.0, 0.3], [-2.0, 1.0, -2.5]])
    m = mirror_pose(pose, t.center)
    assert torch.allclose(m[:, 0], 2 * t.center[:, 0] - pose[:, 0])
    fwd, mfwd = torch.stack([pose[:, 2].cos(), pose[:, 2].sin()], -1), torch.stack([m[:, 2].cos(), m[:, 2].sin()], -1)
    assert torch.allclose(mfwd, fwd * torch.tensor([-1.0, 1.0]), atol=1e-6)   # heading mirrored
    assert torch.allclose(mirror_pose(m, t.center), pose, atol=1e-6)


def test_weak_mirror_negatives_add_the_mirrored_own_tile_to_each_row():
    """weak_mirror_negatives: row i of the 3-DoF loss ranks B tiles plus its own tile mirrored,
    each max-pooled over its grid (the mirrored one around the mirrored noisy pose), by hand."""
    from cross.models.hypotheses import mirror_pose
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    B = b.pose_init.shape[0]
    cfg = LossConfig(supervision="weak_3dof", hypotheses=base, mono_weight=0,
                     weak_mirror_negatives=True)
    got = float(training_loss(model, b, cfg)["rank"])
    plain = float(training_loss(model, b, cfg.model_copy(update={"weak_mirror_negatives": False}))["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_3dof"), cfg)
        gi, tj = torch.arange(B).repeat_interleave(B), torch.arange(B).repeat(B)
        grid = lambda c: grid_hypotheses(c, 3, 4, 6.0, math.pi)
        m = model.score(prep.pair(gi, tj), grid(b.pose_init)[tj])[0].max(1).values.view(B, B)
        mirrored = dataclasses.replace(prep, target=prep.target.mirrored())
        mm = model.score(mirrored, grid(mirror_pose(b.pose_init, prep.target.center)))[0].max(1).values
        logits = torch.cat([m, mm[:, None]], 1) * model.logit_scale()
        want = float((torch.logsumexp(logits, 1) - logits.diagonal()).mean())
    assert got == pytest.approx(want, rel=1e-5) and got > plain
    with pytest.raises(ValidationError, match="weak_mirror_negatives"):
        LossConfig(supervision="weak_2dof", weak_mirror_negatives=True)


def test_weak_refine_from_step_keeps_the_grid_max_pool_before_it():
    cfg = LossConfig(supervision="weak_2dof", weak_refine_levels=2, weak_refine_from_step=300)
    assert cfg.at_step(299).weak_refine_levels == 0 and cfg.at_step(300) == cfg
    with pytest.raises(ValidationError, match="weak_refine_from_step"):
        LossConfig(supervision="weak_2dof", weak_refine_from_step=5)


def test_weak_near_yaws_add_max_pooled_columns_a_few_degrees_off_the_true_yaw():
    """weak_near_yaws: the 2-DoF ranking gets n more yaw columns, each the label column's
    translations at the true yaw +- a draw in weak_near_yaw_deg; by hand from model.score,
    with the generator's draws replayed."""
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses, uniform_rows
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    cfg = LossConfig(supervision="weak_2dof", hypotheses=base, mono_weight=0,
                     weak_near_yaws=3, weak_near_yaw_deg=(5.0, 20.0), weak_near_from_step=10)
    assert cfg.at_step(9).weak_near_yaws == 0 and cfg.at_step(10) == cfg
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    B = b.pose_true.shape[0]
    got = float(training_loss(model, b, cfg, torch.Generator().manual_seed(4))["rank"])
    plain = float(training_loss(model, b, cfg.at_step(0), torch.Generator().manual_seed(4))["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_2dof"), cfg)
        centre = torch.cat([b.pose_init[:, :2], b.pose_true[:, 2:]], 1)
        grid = grid_hypotheses(centre, 3, 4, 6.0, math.pi).view(B, 9, 4, 3)   # (x, y) major
        u = uniform_rows(torch.Generator().manual_seed(4), B, 3, 2)
        dyaw = torch.where(u[..., 0] < 0.5, -1.0, 1.0) * torch.deg2rad(5 + 15 * u[..., 1])
        assert ((dyaw.abs() >= math.radians(5)) & (dyaw.abs() <= math.radians(20))).all()
        near = grid[:, :, 2:3].expand(B, 9, 3, 3).clone()     # the true yaw's column, 3 times
        near[..., 2] = near[..., 2] + dyaw[:, None, :].to(near.dtype)
        poses = torch.cat([grid, near], 2)                     # (B, 9, 7, 3)
        m, _ = model.score(prep, poses.reshape(B, 63, 3))
        logits = m.view(B, 9, 7).max(1).values * model.logit_scale()
        want = float((torch.logsumexp(logits, 1) - logits[:, 2]).mean())    # label: offset 0
    assert got == pytest.approx(want, rel=1e-5) and got > plain

    # with weak_refine_levels every column, the near ones too, is max-pooled over its own
    # translation search (the same draws: the search takes none)
    from cross.models.inference import search_c2f
    cfg_r = cfg.model_copy(update={"weak_refine_levels": 1, "weak_near_from_step": 0})
    got = float(training_loss(model, b, cfg_r, torch.Generator().manual_seed(4))["rank"])
    with torch.no_grad():
        cols = torch.cat([grid[:, 4], near[:, 4]], 1)          # (B, 7, 3) at the noisy (x, y)
        rows = torch.arange(B).repeat_interleave(7)
        pairs = prep.pair(rows, rows)
        res = search_c2f(lambda p: model.score(pairs, p)[0], cols.reshape(-1, 3), 6.0, 0.0,
                         3, 1, 5, 5, 1, 2, peaks=True)
        logits = res.scores.max(1).values.view(B, 7) * model.logit_scale()
        want = float((torch.logsumexp(logits, 1) - logits[:, 2]).mean())
    assert got == pytest.approx(want, rel=1e-5)
    for bad in ({"supervision": "full"}, {"hypotheses": {"mode": "random"}}):
        with pytest.raises(ValidationError, match="weak_near_yaws"):
            LossConfig(**{"supervision": "weak_2dof", "weak_near_yaws": 2, **bad})
    with pytest.raises(ValidationError, match="weak_near_yaw_deg"):
        LossConfig(supervision="weak_2dof", weak_near_yaws=2, weak_near_yaw_deg=(10.0, 5.0))


def test_weak_marginal_pool_ranks_each_yaw_column_by_its_summed_likelihood():
    """weak_pool 'marginal' on a real 2-DoF batch: the rank term is the true yaw's share of
    exp(m / tau) summed over every hypothesis, by hand from model.score; full supervision
    refuses it (nothing is pooled there)."""
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    cfg = LossConfig(supervision="weak_2dof", hypotheses=base, mono_weight=0, weak_pool="marginal")
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    B = b.pose_true.shape[0]
    got = float(training_loss(model, b, cfg, torch.Generator().manual_seed(4))["rank"])
    hard = float(training_loss(model, b, cfg.model_copy(update={"weak_pool": "max"}),
                               torch.Generator().manual_seed(4))["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_2dof"), cfg)
        centre = torch.cat([b.pose_init[:, :2], b.pose_true[:, 2:]], 1)
        poses = grid_hypotheses(centre, 3, 4, 6.0, math.pi)                 # (B, 9 * 4, 3)
        z = (model.score(prep, poses)[0] * model.logit_scale()).view(B, 9, 4)
        want = float((torch.logsumexp(z.flatten(1), 1) - torch.logsumexp(z[:, :, 2], 1)).mean())
    assert got == pytest.approx(want, rel=1e-5) and got != pytest.approx(hard, rel=1e-3)
    with pytest.raises(ValidationError, match="weak_pool"):
        LossConfig(supervision="full", weak_pool="marginal")


def test_plot_runs_script_on_a_trained_run(tiny_run, tmp_path):
    """scripts/plot_runs.py (docs/recipe.md's start figure): window means of a train_log key
    by hand, the figure written from a real run folder, a folder without logs refused."""
    mod = load_script("plot_runs")
    rows = [{"step": s, "rank": float(s)} for s in range(1, 8)] + [{"step": 8}]
    steps, means = mod.smoothed(rows, "rank", 3)
    assert steps.tolist() == [3.0, 6.0] and means.tolist() == [2.0, 5.0]
    out = tmp_path / "c.png"
    assert mod.main([str(tiny_run), "--key", "loss", "--smooth", "2", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    with pytest.raises(SystemExit):
        mod.main([str(tmp_path), "--out", str(tmp_path / "d.png")])


def test_outside_box_hypotheses_lie_on_the_tile_outside_the_noise_square():
    """Every drawn pose is on its tile, farther than box_m (Chebyshev) from the noisy
    translation, with a yaw in [-pi, pi); rows of a global draw equal the draw of their slice;
    a tile inside the square has no such place (ok False)."""
    from cross.models.hypotheses import RowSlice, outside_box_hypotheses
    centre = torch.tensor([[3.0, -5.0, 0.4], [-10.0, 12.0, -2.0], [0.0, 0.0, 0.0]])
    tile_c = torch.tensor([[0.0, 0.0], [-2.0, 4.0], [100.0, 100.0]])
    half = torch.tensor([18.0, 20.0, 3.0])
    centre[2, :2] = tile_c[2]           # a 6 m tile inside the 20 m square: nowhere outside
    poses, ok = outside_box_hypotheses(centre, tile_c, half, 8.0, 50, torch.Generator().manual_seed(3))
    assert poses.shape == (3, 50, 3) and ok.tolist() == [True, True, False]
    p, c, t, hh = poses[:2], centre[:2], tile_c[:2], half[:2]
    assert ((p[..., :2] - t[:, None]).abs() <= hh[:, None, None] + 1e-5).all()
    assert ((p[..., :2] - c[:, None, :2]).abs() > 8.0).any(-1).all()
    assert (p[..., 2] >= -math.pi).all() and (p[..., 2] < math.pi).all()
    assert len({tuple(r) for r in p[0].tolist()}) == 50            # distinct draws, not cycled
    whole, _ = outside_box_hypotheses(centre, tile_c, half, 8.0, 50, RowSlice(torch.Generator().manual_seed(3), 0, 3))
    part, _ = outside_box_hypotheses(centre[1:2], tile_c[1:2], half[1:2], 8.0, 50,
                                     RowSlice(torch.Generator().manual_seed(3), 1, 3))
    assert torch.equal(whole, poses) and torch.equal(part, poses[1:2])


def test_weak_outside_negatives_add_the_own_tile_outside_the_square_by_hand():
    """weak_outside_negatives: each row of the 3-DoF (2-DoF) loss gets one more candidate, its
    own tile max-pooled over the poses drawn outside the +-max_xy_m square around the noisy
    pose (at the true yaw for 2-DoF); by hand from model.score with the draws replayed."""
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses, outside_box_hypotheses
    from cross.data.batch import hide_unsupervised
    base = HypothesisConfig(n_xy=3, n_yaw=4, max_xy_m=6.0)
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.7]]))
    B, half = b.pose_init.shape[0], b.sat_mpp * 32
    for sup in ("weak_3dof", "weak_2dof"):
        cfg = LossConfig(supervision=sup, hypotheses=base, mono_weight=0, weak_outside_negatives=20)
        got = float(training_loss(model, b, cfg, torch.Generator().manual_seed(5))["rank"])
        plain = float(training_loss(model, b, cfg.model_copy(update={"weak_outside_negatives": 0}))["rank"])
        with torch.no_grad():
            prep = prepare_for_loss(model, hide_unsupervised(b, sup), cfg)
            scale = model.logit_scale()
            if sup == "weak_3dof":
                centre = b.pose_init
                gi, tj = torch.arange(B).repeat_interleave(B), torch.arange(B).repeat(B)
                grid = grid_hypotheses(centre, 3, 4, 6.0, math.pi)
                inner = model.score(prep.pair(gi, tj), grid[tj])[0].max(1).values.view(B, B)
                label = torch.arange(B)
            else:
                centre = torch.cat([b.pose_init[:, :2], b.pose_true[:, 2:]], -1)
                grid = grid_hypotheses(centre, 3, 4, 6.0, math.pi)   # yaw inner: (B, 9, 4)
                inner = model.score(prep, grid)[0].view(B, 9, 4).max(1).values
                label = torch.full((B,), 2)
            poses, ok = outside_box_hypotheses(centre, b.sat_center, half, 6.0, 20,
                                               torch.Generator().manual_seed(5))
            assert ok.all()
            if sup == "weak_2dof":
                poses[..., 2] = centre[:, None, 2]
            out = model.score(prep, poses)[0].max(1).values
            logits = torch.cat([inner, out[:, None]], 1) * scale
            want = float((torch.logsumexp(logits, 1) - logits[torch.arange(B), label]).mean())
        assert got == pytest.approx(want, rel=1e-5) and got > plain, sup
    assert LossConfig(supervision="weak_3dof", weak_outside_negatives=8,
                      weak_outside_from_step=100).at_step(99).weak_outside_negatives == 0
    with pytest.raises(ValidationError, match="weak_outside_negatives"):
        LossConfig(supervision="full", weak_outside_negatives=8)


def test_outside_band_hypotheses_keep_the_square_and_leave_the_yaw_band():
    """Every drawn pose lies in the +-box_m square around the noisy translation with a yaw
    farther than the band from the noisy yaw (wrapped), the band's complement covered on both
    sides; rows of a global draw equal their slice's."""
    from cross.models.hypotheses import RowSlice, outside_band_hypotheses
    centre = torch.tensor([[3.0, -5.0, 3.0], [-10.0, 12.0, -2.0]])
    band = math.radians(45.0)
    p = outside_band_hypotheses(centre, 8.0, band, 400, torch.Generator().manual_seed(3))
    assert p.shape == (2, 400, 3)
    assert ((p[..., :2] - centre[:, None, :2]).abs() <= 8.0 + 1e-5).all()
    d = torch.remainder(p[..., 2] - centre[:, None, 2] + math.pi, 2 * math.pi) - math.pi
    assert (d.abs() > band - 1e-5).all()
    assert (d > 2.5).any() and (d < -2.5).any() and (d.abs() < 1.0).any()   # both sides, near the band
    assert (p[..., 2] > -math.pi - 1e-6).all() and (p[..., 2] <= math.pi + 1e-6).all()
    part = outside_band_hypotheses(centre[1:2], 8.0, band, 400,
                                   RowSlice(torch.Generator().manual_seed(3), 1, 2))
    assert torch.equal(part, p[1:2])


def test_weak_yaw_negatives_add_the_right_place_at_wrong_headings_by_hand():
    """weak_yaw_negatives: each 3-DoF row gets one more candidate, its own tile max-pooled over
    poses inside the square at yaws outside the band; by hand from model.score with the draws
    replayed after the outside negatives' (the generator's order). Bad configs are refused."""
    from cross.models.losses import prepare_for_loss
    from cross.models.hypotheses import grid_hypotheses, outside_band_hypotheses, outside_box_hypotheses
    from cross.data.batch import hide_unsupervised
    from cross.train.config import TrainConfig
    base = HypothesisConfig(n_xy=3, n_yaw=3, max_xy_m=6.0, max_yaw_deg=45.0)
    model, b = _tiny_model_and_batch()
    b = dataclasses.replace(b, pose_init=b.pose_true + torch.tensor([[3.0, -2.0, 0.5]]))
    B, half = b.pose_init.shape[0], b.sat_mpp * 32
    cfg = LossConfig(supervision="weak_3dof", hypotheses=base, mono_weight=0,
                     weak_outside_negatives=10, weak_yaw_negatives=20)
    got = float(training_loss(model, b, cfg, torch.Generator().manual_seed(5))["rank"])
    plain = float(training_loss(model, b, cfg.model_copy(update={"weak_yaw_negatives": 0}),
                                torch.Generator().manual_seed(5))["rank"])
    with torch.no_grad():
        prep = prepare_for_loss(model, hide_unsupervised(b, "weak_3dof"), cfg)
        scale, centre = model.logit_scale(), b.pose_init
        gi, tj = torch.arange(B).repeat_interleave(B), torch.arange(B).repeat(B)
        grid = grid_hypotheses(centre, 3, 3, 6.0, math.radians(45.0))
        inner = model.score(prep.pair(gi, tj), grid[tj])[0].max(1).values.view(B, B)
        g = torch.Generator().manual_seed(5)
        out_p, ok = outside_box_hypotheses(centre, b.sat_center, half, 6.0, 10, g)
        yaw_p = outside_band_hypotheses(centre, 6.0, math.radians(45.0), 20, g)
        out = model.score(prep, out_p)[0].max(1).values
        yaw = model.score(prep, yaw_p)[0].max(1).values
        logits = torch.cat([inner, out[:, None], yaw[:, None]], 1) * scale
        want = float((torch.logsumexp(logits, 1) - logits.diagonal()).mean())
    assert ok.all() and got == pytest.approx(want, rel=1e-5) and got > plain
    with pytest.raises(ValidationError, match="weak_yaw_negatives"):
        LossConfig(supervision="weak_2dof", weak_yaw_negatives=8)
    with pytest.raises(ValidationError, match="max_yaw_deg < 180"):
        LossConfig(supervision="weak_3dof", weak_yaw_negatives=8)   # the grid's +-180 deg: no band
    with pytest.raises(ValidationError, match="orientation_noise_deg"):
        TrainConfig(loss=cfg, data={"orientation_noise_deg": 90.0, "translation_noise_m": 6.0})
    with pytest.raises(ValidationError, match="translation_noise_m"):
        TrainConfig(loss=cfg, data={"orientation_noise_deg": 45.0, "translation_noise_m": 30.0})
    assert TrainConfig(loss=cfg, data={"orientation_noise_deg": 45.0, "translation_noise_m": 6.0})


def test_search_sweep_script_agrees_with_a_plain_evaluation(tiny_run, tmp_path):
    """scripts/search_sweep.py (docs/recipe.md's kitti-like search table) on the tiny run: its
    c2f and exhaustive rows are what `cross eval` gives on the same samples, a variant equal to
    the run's own shape gives the same numbers, and hypothesis counts are the grids'."""
    import shutil
    from pathlib import Path

    from cross.evaluation.config import EvalSetting
    from cross.train.run_folder import evaluate_run, read_checkpoint, run_data
    mod = load_script("search_sweep")
    tiny_run = Path(shutil.copytree(tiny_run, tmp_path / "run"))   # evaluate_run writes into it
    _, _, cfg = read_checkpoint(tiny_run)
    topk = cfg.eval.search.c2f_topk
    rows = {r["variant"]: r for r in mod.sweep(
        tiny_run, Path(run_data(tiny_run)), "test_same", 4, 10.0,
        [mod.parse_variant(f"same:c2f_topk={topk}"), mod.parse_variant("k1:c2f_topk=1")])}
    settings = [EvalSetting(orientation_noise_deg=10, translation_noise_m=20, search=s)
                for s in ("c2f", "exhaustive")]
    doc = evaluate_run(tiny_run, None, "test_same", settings=settings, max_samples=4,
                       progress=False)
    for got in doc["by_setting"]:
        row = rows[got["search"]]
        assert row["n"] == got["n"]
        assert row["median_m"] == pytest.approx(got["loc_median_m"], abs=1e-4)
        assert row["lateral_median_m"] == pytest.approx(got["lateral_median_m"], abs=1e-4)
    assert {k: v for k, v in rows["same"].items() if k != "variant"} == \
        {k: v for k, v in rows["c2f"].items() if k != "variant"}
    s = cfg.eval.search
    assert rows["exhaustive"]["hypotheses"] == s.n_xy ** 2 * 17      # +-10 deg: 17 yaw steps
    assert rows["exhaustive"]["missed"] == 0.0                        # it cannot miss itself
    fine = s.c2f_fine_xy ** 2 * s.c2f_fine_yaw
    assert rows["k1"]["hypotheses"] == s.c2f_coarse_xy ** 2 * 5 + s.c2f_levels * fine
    alone = mod.sweep(tiny_run, Path(run_data(tiny_run)), "test_same", 4, 10.0, [],
                      exhaustive=False)
    assert [r["variant"] for r in alone] == ["c2f"] and alone[0]["missed"] is None
    assert alone[0]["median_m"] == rows["c2f"]["median_m"]


def test_search_sweep_rot90_tta_is_invariant_to_a_quarter_turn_of_the_input(tiny_run):
    """The tile-turn averaging of scripts/search_sweep.py (`rot90_score_fn`): its score is a mean
    over the group of quarter turns, so turning the input tile (with its poses) by one more
    quarter turn permutes the four terms and leaves the score unchanged, while the model's own
    score is not rotation-invariant."""
    from pathlib import Path

    from torch.utils.data import DataLoader, Subset

    from cross.data.loader import collate
    from cross.evaluation.config import EvalSetting
    from cross.evaluation.predict import eval_dataset
    from cross.train.augment import rotate_pose, sat_rot90
    from cross.train.run_folder import load_run, run_data
    mod = load_script("search_sweep")
    cfg, model, _, _ = load_run(tiny_run, "best")
    setting = EvalSetting(orientation_noise_deg=180, translation_noise_m=10.0)
    ds = eval_dataset(cfg.data, cfg.eval, Path(run_data(tiny_run)), "test_same", setting, None)
    batch = next(iter(DataLoader(Subset(ds, range(2)), batch_size=2, collate_fn=collate)))
    B, K = 2, 16
    g = torch.Generator().manual_seed(0)
    poses = batch.pose_true[:, None, :] + torch.cat(
        [torch.rand(B, K, 2, generator=g) * 8 - 4, torch.rand(B, K, 1, generator=g) * 6 - 3], -1)
    centre = batch.sat_center.repeat_interleave(K, 0)
    one = torch.ones(B * K, dtype=torch.long)
    turned_batch = sat_rot90(batch, torch.ones(B, dtype=torch.long))
    turned = rotate_pose(poses.reshape(-1, 3), centre, one).view(B, K, 3)
    with torch.no_grad():
        tta = mod.rot90_score_fn(model, batch)(poses)
        tta_turned = mod.rot90_score_fn(model, turned_batch)(turned)
        plain = model.score(model.prepare(batch), poses, 4096)[0]
        plain_turned = model.score(model.prepare(turned_batch), turned, 4096)[0]
    assert torch.allclose(tta, tta_turned, atol=1e-5, rtol=1e-5)
    assert not torch.allclose(plain, plain_turned, atol=1e-3)   # what the averaging removes
