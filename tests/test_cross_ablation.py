"""Localization ablations (docs/ablations.md): point-wise matching, pose regression, 2D baseline.

Hand-computed point-wise scores, soft-argmax and Procrustes identities, the L1 loss, the four
variants of the paper's ablation table training on the tiny dataset, localize, config refusal.
"""

from __future__ import annotations

import json
import math

import pytest
import torch
from pydantic import ValidationError

from simworld.config import ConfigError
from simworld.geometry import EquirectCamera, angle_error_deg

from cross.config import LossConfig, ModelConfig, SearchConfig
from cross.models.alignment import GroundTarget, SatelliteTarget
from cross.models.hypotheses import grid_hypotheses
from cross.models.inference import localize
from cross.models.losses import training_loss
from cross.models.matching import POINTWISE_EPS, score_hypotheses_pointwise
from cross.models.nodes import Nodes
from cross.models.regression import (
    _angle, pose_l1, procrustes_pose, satellite_pixel_xy, soft_argmax_pose, weighted_procrustes,
)
from cross.train.config import load_train_config
from cross.train.data import train_dataset, train_loader
from cross.train.distributed import DistInfo, step_loss
from cross.train.run_folder import build_model
from cross.train.trainer import build_optimizer

from conftest import TRAIN_TINY

# the rows of the paper's table: (1) baseline, (2) + 3D-grounded alignment,
# (3) + structure-aware matching, (4) + hypothesis ranking = full CROSS
REG2, REG3 = {"kind": "regression", "alignment": "2d"}, {"kind": "regression", "alignment": "3d"}
VARIANTS = {
    "baseline": {"model.objective": REG2, "model.matching": {"kind": "pointwise"}},
    "3dga": {"model.objective": REG3, "model.matching": {"kind": "pointwise"}},
    "3dga_sam": {"model.objective": REG3, "model.matching": {"kind": "structure"}},
    "full": {"model.objective": {"kind": "ranking"}, "model.matching": {"kind": "structure"}},
}


# ------------------------------------------------------------------------------------------
# point-wise matching by hand


def _pointwise_case():
    """2 nodes, one 4 x 4 map (tile centre (0, 0), 1 m / px, north up).

    Pixel (row 0, col 0) holds e1 (world (-1.5, 1.5)), pixel (row 2, col 3) holds e2 (world
    (1.5, -0.5)), all others zero. Node 1 = e1 and node 2 = e2, placed (pose (0, 0, 0)) exactly
    on their pixels: world x = Z_cam, y = -X_cam at yaw 0.
    """
    emb = torch.zeros(1, 2, 4, 4)
    emb[0, :, 0, 0] = torch.tensor([1.0, 0.0])
    emb[0, :, 2, 3] = torch.tensor([0.0, 1.0])
    rel = torch.zeros(1, 1, 4, 4)
    rel[0, 0, 0, 0], rel[0, 0, 0, 1], rel[0, 0, 2, 3] = 0.5, 0.2, -0.2
    target = SatelliteTarget([emb], [rel], torch.zeros(1, 2), torch.ones(1), 4)
    nodes = Nodes(uv=torch.zeros(1, 2, 2), emb=torch.tensor([[[1.0, 0.0], [0.0, 1.0]]]),
                  rel=torch.tensor([[0.3, -0.1]]), depth=torch.ones(1, 2),
                  scale=torch.zeros(2, dtype=torch.long))
    points = torch.tensor([[[-1.5, 0.0, -1.5], [0.5, 0.0, 1.5]]])   # (X, Y, Z) camera
    return nodes, points, target


def test_pointwise_score_by_hand():
    nodes, points, target = _pointwise_case()
    s = 2.0
    p_hit = math.exp(s) / (math.exp(s) + 15)     # softmax over the 16 pixels: cos 1 once, 0 else
    p_miss = 1.0 / (math.exp(s) + 15)
    poses = torch.tensor([[[0.0, 0.0, 0.0],      # both nodes on their own pixels
                           [1.0, 0.0, 0.0],      # node 1 one pixel east (cos 0), node 2 off tile
                           [0.5, 0.0, 0.0]]])    # node 1 between two pixel centres
    m, ml = score_hypotheses_pointwise(nodes, points, torch.zeros(1), target, poses, s,
                                       chunk_size=2)
    w = lambda a, b: torch.tensor([a, b]).softmax(0)
    # H1: logits r_i + r^l = (0.3 + 0.5, -0.1 - 0.2)
    w1 = w(0.8, -0.3)
    m1 = w1[0] * math.log(p_hit) + w1[1] * math.log(p_hit)
    # H2: node 1 reads pixel (0, 1) (r 0.2), node 2 is outside (floor, r 0)
    w2 = w(0.5, -0.1)
    m2 = w2[0] * math.log(p_miss) + w2[1] * math.log(POINTWISE_EPS)
    # H3: u = 1.0 sits halfway: the PROBABILITY is interpolated, then the log is taken;
    # node 2 at u = 4.0 is just outside the tile (u < S)
    w3 = w(0.3 + 0.35, -0.1)
    m3 = w3[0] * math.log(0.5 * (p_hit + p_miss)) + w3[1] * math.log(POINTWISE_EPS)
    torch.testing.assert_close(m[0], torch.stack([m1, m2, m3]).float(), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(ml[..., 0], m)     # one scale: the per-scale score is the same


def test_pointwise_through_the_model_and_ground_target_refused():
    torch.manual_seed(0)
    net = CrossModel_tiny(matching={"kind": "pointwise"})
    nodes, points, target = _pointwise_case()
    from cross.models.cross_model import GroundMaps, Prepared
    prep = Prepared(GroundMaps([], [], [], []), nodes, points, torch.zeros(1), target)
    poses = torch.zeros(1, 1, 3)
    m, _ = net.score(prep, poses)
    ref, _ = score_hypotheses_pointwise(nodes, points, torch.zeros(1), target, poses,
                                        net.logit_scale())
    torch.testing.assert_close(m, ref)
    ground = GroundTarget([torch.zeros(1, 2, 4, 8)], [torch.zeros(1, 1, 4, 8)],
                          torch.zeros(1, 3), torch.zeros(1), EquirectCamera(8, 4))
    with pytest.raises(NotImplementedError, match="pointwise"):
        net.score(Prepared(prep.ground, nodes, points, torch.zeros(1), ground), poses)


def CrossModel_tiny(**kw):
    from cross.models.cross_model import CrossModel
    return CrossModel(ModelConfig(num_nodes=16, cnn_width=8, feat_dim=16, **kw))


# ------------------------------------------------------------------------------------------
# regression pieces by hand


def test_soft_argmax_pose_by_hand_with_yaw_wrap():
    d = math.radians
    poses = torch.tensor([[[1.0, 2.0, d(179.0)], [3.0, -2.0, d(-179.0)]]], dtype=torch.float64)
    even = soft_argmax_pose(torch.zeros(1, 2, dtype=torch.float64), poses, 1.0)[0]
    assert even[0].item() == pytest.approx(2.0) and even[1].item() == pytest.approx(0.0)
    # the mean of +179 and -179 deg is 180 deg, not 0
    assert angle_error_deg(math.degrees(even[2].item()), 180.0) < 1e-9
    m = torch.tensor([[math.log(3.0), 0.0]], dtype=torch.float64) / 2.0
    p = soft_argmax_pose(m, poses, 2.0)[0]             # scale 2: p = (3/4, 1/4)
    assert p[0].item() == pytest.approx(0.75 * 1 + 0.25 * 3)
    assert p[1].item() == pytest.approx(0.75 * 2 - 0.25 * 2)
    yaw = math.atan2(0.75 * math.sin(d(179)) + 0.25 * math.sin(d(-179)),
                     0.75 * math.cos(d(179)) + 0.25 * math.cos(d(-179)))
    assert p[2].item() == pytest.approx(yaw) and 179.0 < math.degrees(yaw) < 180.0


def test_weighted_procrustes_recovers_a_known_pose_exactly():
    g = torch.Generator().manual_seed(3)
    a = torch.randn(2, 12, 2, generator=g, dtype=torch.float64) * 10
    w = torch.rand(2, 12, generator=g, dtype=torch.float64)
    true = torch.tensor([[3.2, -1.5, math.radians(170.0)], [-40.0, 7.0, math.radians(-95.0)]],
                        dtype=torch.float64)
    c, s = torch.cos(true[:, 2:]), torch.sin(true[:, 2:])
    b = torch.stack([c * a[..., 0] - s * a[..., 1], s * a[..., 0] + c * a[..., 1]], -1) \
        + true[:, None, :2]
    b[:, -1] += 50.0          # an outlier with weight 0 must not move the fit
    w[:, -1] = 0.0
    torch.testing.assert_close(weighted_procrustes(a, b, w), true, atol=1e-10, rtol=0)


def test_procrustes_yaw_gradient_is_atan2s_damped_and_bounded_where_matches_coincide():
    # the angle is atan2's exactly; its gradient is atan2's times r^2 / (r^2 + d^2)
    sin = torch.tensor([0.3, -2.0, 40.0], dtype=torch.float64, requires_grad=True)
    cos = torch.tensor([-0.4, 1.0, 30.0], dtype=torch.float64, requires_grad=True)
    d = 1.0
    yaw = _angle(sin, cos, d)
    assert torch.equal(yaw, torch.atan2(sin, cos))
    yaw.sum().backward()
    r2 = sin.detach() ** 2 + cos.detach() ** 2
    torch.testing.assert_close(sin.grad, cos.detach() / (r2 + d * d), atol=1e-15, rtol=0)
    torch.testing.assert_close(cos.grad, -sin.detach() / (r2 + d * d), atol=1e-15, rtol=0)
    # matches b almost at their centroid (r ~ 1e-6 m^2): atan2's own gradient explodes, the
    # damped one stays below 1 / (2 d) per unit of (sin, cos) times the points' spread
    g = torch.Generator().manual_seed(5)
    a = torch.randn(1, 16, 2, generator=g, dtype=torch.float64) * 7
    b = 3.0 + torch.randn(1, 16, 2, generator=g, dtype=torch.float64) * 1e-7
    w = torch.rand(1, 16, generator=g, dtype=torch.float64)
    norms = {}
    for damping in (0.0, d):
        bb = b.clone().requires_grad_(True)
        weighted_procrustes(a, bb, w, damping)[0, 2].backward()
        norms[damping] = bb.grad.norm().item()
    assert norms[0.0] > 1e5 and norms[d] < 0.5 / d * 7 * 4


def test_pose_l1_by_hand():
    d = math.radians
    pred = torch.tensor([[1.0, 2.0, d(179.0)], [0.0, 0.0, d(10.0)]])
    true = torch.tensor([[1.5, 1.0, d(-179.0)], [2.0, -1.0, d(-20.0)]])
    per = [0.5 + 1.0 + 10.0 * d(2.0), 2.0 + 1.0 + 10.0 * d(30.0)]   # yaw wraps: 2 deg
    assert pose_l1(pred, true, 10.0).item() == pytest.approx(sum(per) / 2, rel=1e-5)
    assert pose_l1(pred, true, 10.0, "sum").item() == pytest.approx(sum(per), rel=1e-5)
    assert pose_l1(pred, true, 0.0, "sum").item() == pytest.approx(4.5, rel=1e-5)


def test_satellite_pixel_xy_is_the_ortho_camera_at_pixel_centres():
    t = SatelliteTarget([], [], torch.tensor([[10.0, -4.0]]), torch.tensor([0.5]), 8)
    xy = satellite_pixel_xy(t, 2, 2)[0]   # a stride-4 map: centres at full-res (2, 2), (6, 2), ...
    expect = torch.tensor([[10 - 1.0, -4 + 1.0], [10 + 1.0, -4 + 1.0],
                           [10 - 1.0, -4 - 1.0], [10 + 1.0, -4 - 1.0]])
    torch.testing.assert_close(xy, expect)


# ------------------------------------------------------------------------------------------
# the variants on the tiny dataset


@pytest.fixture(scope="module")
def tiny_batches(tiny_dataset, tmp_path_factory):
    cfg = load_train_config(TRAIN_TINY)
    ds = train_dataset(cfg, tiny_dataset, tmp_path_factory.mktemp("ablation"))
    return [b.to(torch.device("cpu")) for b in train_loader(ds, cfg, 0, 3)]


def _variant_cfg(name, **extra):
    return load_train_config(TRAIN_TINY, {**VARIANTS[name], **extra})


def test_regression_loss_is_the_l1_of_the_soft_argmax(tiny_batches):
    cfg = _variant_cfg("3dga_sam")
    torch.manual_seed(0)
    net = build_model(cfg, torch.device("cpu"))
    b = tiny_batches[0]
    out = training_loss(net, b, cfg.loss)
    h = cfg.loss.hypotheses
    with torch.no_grad():
        prep = net.prepare(b)
        poses = grid_hypotheses(b.pose_init, h.n_xy, h.n_yaw, h.max_xy_m, h.max_yaw_rad)
        m, _ = net.score(prep, poses)
        p = (m * net.logit_scale()).softmax(-1)
        x, y = (p * poses[..., 0]).sum(-1), (p * poses[..., 1]).sum(-1)
        yaw = torch.atan2((p * poses[..., 2].sin()).sum(-1), (p * poses[..., 2].cos()).sum(-1))
        t = b.pose_true
        dyaw = torch.remainder(yaw - t[:, 2] + math.pi, 2 * math.pi) - math.pi
        hand = ((x - t[:, 0]).abs() + (y - t[:, 1]).abs() + 10.0 * dyaw.abs()).mean()
    torch.testing.assert_close(out["rank"], hand, atol=1e-4, rtol=1e-5)
    torch.testing.assert_close(out["loss"], out["rank"] + 0.1 * out["mono"], atol=1e-5,
                               rtol=1e-6)
    assert out["mono"] > 0 and set(out) == {"loss", "rank", "mono", "logit_scale", "nodes"}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_each_variant_trains_and_localizes(name, tiny_batches):
    cfg = _variant_cfg(name)
    net = build_model(cfg, torch.device("cpu"))
    opt = build_optimizer(cfg, net)
    for step, b in enumerate(tiny_batches):
        out = step_loss(net, b, cfg.loss, torch.Generator().manual_seed(step), DistInfo())
        assert torch.isfinite(out["loss"]) and out["rank"] > 0
        opt.zero_grad()
        out["loss"].backward()
        grads = [p.grad for p in net.parameters() if p.grad is not None]
        assert all(torch.isfinite(g).all() for g in grads)
        opt.step()
    net.eval()
    b = tiny_batches[0]
    ex_cfg = SearchConfig(n_xy=3, n_yaw=8, max_xy_m=10.0)
    c2f_cfg = SearchConfig(search="c2f", max_xy_m=10.0, c2f_coarse_xy=3, c2f_coarse_yaw=4,
                           c2f_fine_xy=3, c2f_fine_yaw=3, c2f_levels=1, c2f_topk=2)
    ex, c2f = localize(net, b, ex_cfg), localize(net, b, c2f_cfg)
    for r in (ex, c2f):
        assert r.pose.shape == (2, 3) and torch.isfinite(r.pose).all()
        assert torch.isfinite(r.score).all()
    if name == "baseline":     # no hypotheses: the Procrustes pose, whatever the centre
        assert ex.hypotheses.shape == (2, 1, 3)
        torch.testing.assert_close(ex.pose, c2f.pose)
        other = localize(net, b, ex_cfg, centre=b.pose_init + 5.0)
        torch.testing.assert_close(other.pose, ex.pose)
        with torch.no_grad():
            torch.testing.assert_close(procrustes_pose(net, net.prepare(b))[0], ex.pose)
    elif name == "full":       # ranking: the argmax over the grid / all c2f levels
        assert ex.hypotheses.shape == (2, 9 * 8, 3) and len(c2f.levels) == 2
    else:                      # regression: the soft-argmax over the (coarse) grid
        assert ex.hypotheses.shape == (2, 9 * 8, 3)
        assert c2f.hypotheses.shape == (2, 9 * 4, 3) and len(c2f.levels) == 1
        for r in (ex, c2f):
            torch.testing.assert_close(
                r.pose, soft_argmax_pose(r.scores, r.hypotheses, net.logit_scale()))


def test_baseline_trains_depth_through_the_2d_points(tiny_batches):
    cfg = _variant_cfg("baseline", **{"loss.mono_weight": 0.0})
    net = build_model(cfg, torch.device("cpu"))
    out = net.loss(tiny_batches[0], cfg.loss)   # its objective: ProcrustesRegression
    assert out["mono"] == 0
    out["loss"].backward()
    grad = net.structure.depth[-1].weight.grad
    assert grad is not None and grad.abs().sum() > 0
    assert net.structure.unc[-1].weight.grad is None      # only the mono loss trains sigma


def test_baseline_through_the_trainer_and_validation(tiny_dataset, tmp_path):
    import json

    from cross.train.trainer import train
    cfg = _variant_cfg("baseline", **{"optim.max_steps": 2, "eval.val_max_samples": 2})
    res = train(cfg, tiny_dataset, tmp_path / "run", progress=False)
    log = [json.loads(l) for l in (tmp_path / "run" / "train_log.jsonl").read_text().splitlines()]
    val = json.loads((tmp_path / "run" / "val_log.jsonl").read_text().splitlines()[-1])
    assert res.step == 2 and len(log) == 2 and all(math.isfinite(r["loss"]) for r in log)
    assert math.isfinite(val["val_loc_median_m"]) and val["n"] == 2
    assert json.loads((tmp_path / "run" / "config.json").read_text())["model"]["objective"] == REG2


# ------------------------------------------------------------------------------------------
# invalid combinations


def test_invalid_combinations_name_the_key():
    with pytest.raises(ValidationError, match="alignment '2d'.*'pointwise'"):
        ModelConfig(objective=REG2)
    with pytest.raises(ValidationError, match="alignment"):   # alignment belongs to regression
        ModelConfig(objective={"kind": "ranking", "alignment": "2d"},
                    matching={"kind": "pointwise"})
    ModelConfig(objective=REG2, matching={"kind": "pointwise"})   # the baseline is fine
    with pytest.raises(ConfigError, match="'model'.*alignment '2d'"):
        load_train_config(TRAIN_TINY, {"model.objective": REG2})
    with pytest.raises(ConfigError, match="regression.*loss.supervision 'full'"):
        load_train_config(TRAIN_TINY, {"model.objective": REG3,
                                       "loss.supervision": "weak_2dof"})
    with pytest.raises(ConfigError, match="model.matching"):
        load_train_config(TRAIN_TINY, {"model.matching": {"kind": "cosine"}})
    with pytest.raises(ConfigError, match="'loss.regression_yaw_weight'"):
        load_train_config(TRAIN_TINY, {"loss.regression_yaw_weight": -1.0})
    net = CrossModel_tiny(objective=REG3)
    with pytest.raises(ValueError, match="loss.supervision 'full'"):
        training_loss(net, {}, LossConfig(supervision="weak_3dof"))


def test_runs_stored_with_the_old_ablation_keys_still_load():
    """config.json of runs trained before the tagged configs: regression / alignment / matching
    flags become objective / matching configs, so evaluation, analyses and reuse read them."""
    from cross.train.config import config_from_json
    cfg = load_train_config(TRAIN_TINY)
    old = json.loads(cfg.to_json())
    old["model"].pop("objective")
    old["model"].update(regression=True, alignment="2d", matching="pointwise")
    got = config_from_json(json.dumps(old), "old/config.json")
    assert got.model.objective.kind == "regression" and got.model.objective.alignment == "2d"
    assert got.model.matching.kind == "pointwise"
    old["model"].update(regression=False, alignment="3d", matching="structure")
    assert config_from_json(json.dumps(old), "old/config.json") == cfg
