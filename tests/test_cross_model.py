"""CROSS model: decoder strides, DINOv2 local weights, weak losses' blindness, training."""

import math
from types import SimpleNamespace

import pytest
import torch
from pydantic import ValidationError

from simworld.geometry import EquirectCamera, PinholeCamera

from cross.config import HypothesisConfig, LossConfig, ModelConfig, SearchConfig
from cross.data.batch import Batch, BatchError, check_batch
from cross.models.cross_model import CrossModel
from cross.models.dinov2 import build_dinov2, load_dinov2
from cross.models.inference import localize
from cross.models.losses import training_loss

TINY = dict(num_nodes=32, cnn_width=8, feat_dim=16)
HYP = HypothesisConfig(n_xy=5, n_yaw=5, max_xy_m=6.0, max_yaw_deg=60.0)


def _batch(B=2, model="pinhole", seed=0):
    g = torch.Generator().manual_seed(seed)
    H = 32
    W = 64
    b = dict(ground=torch.rand(B, 3, H, W, generator=g),
             cam_height=torch.full((B,), 1.6), sat=torch.rand(B, 3, 64, 64, generator=g),
             sat_center=torch.randn(B, 2, generator=g) * 10, sat_mpp=torch.full((B,), 0.5),
             mono_prior=torch.rand(B, 1, H, W, generator=g) + 0.5)
    K = torch.tensor([[32.0, 0, 32], [0, 32, 16], [0, 0, 1]]).expand(B, 3, 3).clone()
    b["ground_camera"] = PinholeCamera(W, H, K) if model == "pinhole" else EquirectCamera(W, H)
    true = torch.cat([b["sat_center"] + torch.randn(B, 2, generator=g) * 2,
                      (torch.rand(B, 1, generator=g) - 0.5) * 6], 1)
    b["pose_true"] = true
    b["pose_init"] = true + torch.tensor([1.5, -1.0, 0.2])
    return Batch(**b)


def test_decoder_outputs_true_strides_cnn():
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY))
    for H, W in ((32, 64), (40, 24)):
        feats = model.features(torch.rand(1, 3, H, W))
        assert [tuple(f.shape) for f in feats] == [(1, 16, H // l, W // l) for l in (1, 2, 4, 8)]


EXPECTED_BLOCK_KEYS = ["norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
                       "attn.proj.weight", "attn.proj.bias", "ls1.gamma", "norm2.weight",
                       "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias", "mlp.fc2.weight",
                       "mlp.fc2.bias", "ls2.gamma"]


def test_dinov2_local_weights_round_trip(tmp_path):
    torch.manual_seed(0)
    vit = build_dinov2("dinov2_vits14")
    state = vit.state_dict()
    expected = {"cls_token", "pos_embed", "mask_token", "patch_embed.proj.weight",
                "patch_embed.proj.bias", "norm.weight", "norm.bias"}
    expected |= {f"blocks.{i}.{k}" for i in range(12) for k in EXPECTED_BLOCK_KEYS}
    assert set(state) == expected                       # the official checkpoint's key names
    assert state["pos_embed"].shape == (1, 1 + 37 * 37, 384)
    assert state["patch_embed.proj.weight"].shape == (384, 3, 14, 14)
    path = tmp_path / "dinov2_vits14_pretrain.pth"
    torch.save(state, path)
    loaded = load_dinov2("dinov2_vits14", path)
    x = torch.rand(1, 3, 28, 42)
    a = vit.get_intermediate_layers(x, n=4, reshape=True)
    b = loaded.get_intermediate_layers(x, n=4, reshape=True)
    assert len(a) == 4 and a[0].shape == (1, 384, 2, 3)
    for u, v in zip(a, b):
        torch.testing.assert_close(u, v, rtol=0, atol=0)
    # the same via the model config, frozen, with features at the true strides
    model = CrossModel(ModelConfig(backbone="dinov2_vits14", weights=str(path), **TINY))
    assert not any(p.requires_grad for p in model.encoder.vit.parameters())
    feats = model.features(torch.rand(1, 3, 32, 64))   # resized to 28 x 70 inside
    assert [tuple(f.shape[-2:]) for f in feats] == [(32 // l, 64 // l) for l in (1, 2, 4, 8)]
    with pytest.raises(FileNotFoundError):
        load_dinov2("dinov2_vits14", tmp_path / "missing.pth")
    state.pop("norm.bias")
    torch.save(state, path)
    with pytest.raises(ValueError, match="missing keys"):
        load_dinov2("dinov2_vits14", path)


def test_config_validation():
    with pytest.raises(ValidationError, match="weights"):
        ModelConfig(backbone="dinov2_vitb14")
    with pytest.raises(ValidationError):
        ModelConfig(num_nodes=30)
    with pytest.raises(ValidationError):
        ModelConfig(hidden=3)
    with pytest.raises(ValidationError):
        LossConfig(supervision="2dof_weak")


def test_check_batch_names_the_problem():
    b = _batch()
    check_batch(b)
    one = PinholeCamera(64, 32, b.ground_camera.K[:1])
    with pytest.raises(BatchError, match="ground_camera holds 1 cameras"):
        check_batch(b.replace(ground_camera=one))
    with pytest.raises(BatchError, match="ground_camera"):
        check_batch(b.replace(ground_camera="pinhole"))
    with pytest.raises(BatchError, match="multiple of 8"):
        check_batch(b.replace(ground=torch.rand(2, 3, 30, 64)))


@pytest.mark.parametrize("model", ["pinhole", "equirect"])
def test_weak_2dof_loss_never_reads_true_translation(model):
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    cfg = LossConfig(supervision="weak_2dof", hypotheses=HYP, per_scale_terms=True)
    b = _batch(model=model)
    ref = training_loss(net, b, cfg)["loss"]
    for xy in (torch.full((2, 2), float("nan")), b.pose_true[:, :2] + 7.0):
        other = b.replace(pose_true=torch.cat([xy, b.pose_true[:, 2:]], 1))
        out = training_loss(net, other, cfg)["loss"]
        assert torch.isfinite(out)
        torch.testing.assert_close(out, ref)
    # ... but it does depend on the true yaw
    moved = b.replace(pose_true=b.pose_true + torch.tensor([0.0, 0.0, 0.5]))
    assert not torch.allclose(training_loss(net, moved, cfg)["loss"], ref)


def test_weak_3dof_loss_finite_without_any_true_pose():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    cfg = LossConfig(supervision="weak_3dof", hypotheses=HYP)
    b = _batch(B=3)
    ref = training_loss(net, b, cfg)["loss"]
    blind = b.replace(pose_true=torch.full((3, 3), float("nan")))
    out = training_loss(net, blind, cfg)
    assert torch.isfinite(out["loss"])
    torch.testing.assert_close(out["loss"], ref)
    out["loss"].backward()
    assert net.log_inv_tau.grad is not None and torch.isfinite(net.log_inv_tau.grad)


def test_temperature_initialised_at_0_07():
    net = CrossModel(ModelConfig(**TINY))
    assert net.logit_scale().item() == pytest.approx(1 / 0.07)
    assert net.log_inv_tau.item() == pytest.approx(math.log(1 / 0.07))


@pytest.mark.parametrize("per_scale", [False, True])
def test_optimisation_lowers_full_supervision_loss(per_scale):
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY))
    cfg = LossConfig(supervision="full", hypotheses=HYP, per_scale_terms=per_scale,
                     checkpoint_chunks=per_scale, chunk_size=50)
    b = _batch()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(12):
        out = training_loss(net, b, cfg)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
        losses.append(out["loss"].item())
    assert losses[-1] < 0.7 * losses[0], losses


def test_random_hypotheses_are_reproducible_with_a_generator():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    cfg = LossConfig(hypotheses=HypothesisConfig(mode="random", n_random=40))
    b = _batch()
    with pytest.raises(ValueError, match="Generator"):
        training_loss(net, b, cfg)
    l1 = training_loss(net, b, cfg, torch.Generator().manual_seed(5))["loss"]
    l2 = training_loss(net, b, cfg, torch.Generator().manual_seed(5))["loss"]
    torch.testing.assert_close(l1, l2)


def test_localize_exhaustive_and_c2f_on_the_model():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    b = _batch()
    ex = localize(net, b, SearchConfig(n_xy=5, n_yaw=9, max_xy_m=4.0, max_yaw_deg=40.0))
    assert ex.pose.shape == (2, 3) and ex.score_map.shape == (2, 5, 5, 9)
    c2f = localize(net, b, SearchConfig(search="c2f", max_xy_m=4.0, max_yaw_deg=40.0,
                                        c2f_coarse_xy=3, c2f_coarse_yaw=5, c2f_levels=1))
    assert c2f.pose.shape == (2, 3) and len(c2f.levels) == 2


def test_per_scale_terms_and_sqrt_radius_switches():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    b = _batch()
    base = training_loss(net, b, LossConfig(hypotheses=HYP))["rank"]
    per = training_loss(net, b, LossConfig(hypotheses=HYP, per_scale_terms=True))["rank"]
    sq = training_loss(net, b, LossConfig(hypotheses=HYP, per_scale_terms=True,
                                          per_scale_sqrt_radius=True))["rank"]
    assert per > base and sq > base and not torch.isclose(per, sq)
    mean = training_loss(net, b, LossConfig(hypotheses=HYP))["loss"]
    total = training_loss(net, b, LossConfig(hypotheses=HYP, reduction="sum"))["loss"]
    assert total > mean


def test_ground_reference_target_scores():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY)).eval()
    b = _batch()
    from cross.models.matching import score_hypotheses
    with torch.no_grad():
        prep = net.prepare(b)
        ref = net.reference_target(torch.rand(2, 3, 32, 64), b.pose_true, b.cam_height,
                                   b.ground_camera)
        m, ml = score_hypotheses(prep.nodes, prep.points_cam, prep.cam_z, ref,
                                 b.pose_init[:, None].repeat(1, 4, 1))
    assert m.shape == (2, 4) and ml.shape == (2, 4, 4) and torch.isfinite(m).all()


def test_ranking_alone_trains_depth_through_the_2d_3d_2d_pathway():
    torch.manual_seed(0)
    net = CrossModel(ModelConfig(**TINY))
    b = _batch().replace(mono_prior=None)
    training_loss(net, b, LossConfig(hypotheses=HYP))["loss"].backward()
    grad = net.structure.depth[-1].weight.grad
    assert grad is not None and grad.abs().sum() > 0
    assert net.structure.unc[-1].weight.grad is None      # only the mono loss trains sigma


def test_the_config_picks_the_strategies_once():
    from cross.models.objectives import (
        PointwiseMatching, ProcrustesRegression, Ranking, SoftArgmaxRegression, StructureMatching,
    )
    point = {"kind": "pointwise"}
    cases = [({}, Ranking, StructureMatching),
             ({"matching": point}, Ranking, PointwiseMatching),
             ({"objective": {"kind": "regression"}}, SoftArgmaxRegression, StructureMatching),
             ({"objective": {"kind": "regression", "alignment": "2d"}, "matching": point},
              ProcrustesRegression, PointwiseMatching)]
    for over, objective, matcher in cases:
        net = CrossModel(ModelConfig(**TINY, **over))
        assert type(net.objective) is objective and type(net.matcher) is matcher, over


def test_a_new_localizer_needs_only_prepare_score_and_an_objective():
    """The contract of cross/models/base.py: a model that scores hypotheses by their distance
    to a known point gets the paper's losses and search (c2f included) for free."""
    from cross.models.base import Localizer
    from cross.models.objectives import Ranking

    class Beacon(Localizer):
        objective = Ranking()

        class matcher:   # noqa: N801 - a strategy object, as objectives.MATCHERS hold
            @staticmethod
            def score(model, prep, poses, chunk_size, use_checkpoint):
                m = -(poses[..., :2] - prep.beacon[:, None]).norm(dim=-1) - (poses[..., 2] - 0.3).abs()
                return m * model.w, m[..., None].expand(*m.shape, 4)

        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.tensor(1.0))

        def prepare(self, batch):
            return SimpleNamespace(beacon=batch.beacon, nodes=None)

        def logit_scale(self):
            return torch.tensor(10.0)

    b = SimpleNamespace(beacon=torch.tensor([[3.0, -2.0]]), pose_init=torch.zeros(1, 3),
                        pose_true=torch.tensor([[3.0, -2.0, 0.3]]), mono_prior=None)
    model = Beacon()
    res = localize(model, b, SearchConfig(search="c2f", max_xy_m=8.0, max_yaw_deg=180.0))
    torch.testing.assert_close(res.pose, b.pose_true, atol=0.3, rtol=0)
    out = training_loss(model, b, LossConfig(hypotheses=HYP, mono_weight=0))
    out["loss"].backward()
    assert torch.isfinite(out["loss"]) and model.w.grad is not None
