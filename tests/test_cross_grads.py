"""Gradients reach every trainable parameter under each loss; a frozen backbone gets none.

The ranking losses train the encoder, the shared decoder, both semantic-head branches, the
depth branch of the structure head (through the 2D-3D-2D pathway: depth moves the projected
satellite pixel, and bilinear sampling is differentiable in its position) and the temperature.
The log-variance branch is trained by the monocular loss only, so without a prior (or with
lambda = 0) it must get no gradient, and with one it must.
"""

import pytest
import torch

from simworld.geometry import EquirectCamera, PinholeCamera

from cross.config import HypothesisConfig, LossConfig, ModelConfig
from cross.data.batch import Batch
from cross.models.cross_model import CrossModel
from cross.models.dinov2 import build_dinov2
from cross.models.losses import mono_loss_multiscale, training_loss

TINY = dict(num_nodes=32, cnn_width=8, feat_dim=16)
HYP = HypothesisConfig(n_xy=3, n_yaw=5, max_xy_m=4.0, max_yaw_deg=40.0)
MONO_ONLY = ("structure.unc.",)          # parameters only the monocular loss trains


def _batch(B=2, model="equirect", seed=0):
    g = torch.Generator().manual_seed(seed)
    H, W = 32, 64
    b = dict(ground=torch.rand(B, 3, H, W, generator=g),
             cam_height=torch.full((B,), 1.6), sat=torch.rand(B, 3, 32, 32, generator=g),
             sat_center=torch.randn(B, 2, generator=g) * 5, sat_mpp=torch.full((B,), 2.0),
             mono_prior=torch.rand(B, 1, H, W, generator=g) * 20 + 1.0)
    K = torch.tensor([[32.0, 0, 32], [0, 32, 16], [0, 0, 1]]).expand(B, 3, 3).clone()
    b["ground_camera"] = PinholeCamera(W, H, K) if model == "pinhole" else EquirectCamera(W, H)
    true = torch.cat([b["sat_center"] + torch.randn(B, 2, generator=g),
                      (torch.rand(B, 1, generator=g) - 0.5) * 6], 1)
    b["pose_true"] = true
    b["pose_init"] = true + torch.tensor([1.0, -1.0, 0.2])
    return Batch(**b)


def _grads(model, batch, cfg):
    model.zero_grad(set_to_none=True)
    out = training_loss(model, batch, cfg)
    assert torch.isfinite(out["loss"])
    out["loss"].backward()
    return {n: p.grad for n, p in model.named_parameters() if p.requires_grad}


def _has(g):
    return g is not None and torch.isfinite(g).all() and g.abs().sum() > 0


@pytest.mark.parametrize("supervision, ground_model", [
    ("full", "equirect"), ("weak_2dof", "pinhole"), ("weak_3dof", "equirect")])
def test_every_trainable_parameter_gets_a_gradient(supervision, ground_model):
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY)).train()
    batch = _batch(model=ground_model)
    params = [n for n, p in model.named_parameters() if p.requires_grad]
    assert "log_inv_tau" in params and any(n.startswith("encoder.") for n in params)

    # ranking + monocular loss: every parameter
    grads = _grads(model, batch, LossConfig(supervision=supervision, hypotheses=HYP))
    missing = [n for n in params if not _has(grads[n])]
    assert not missing, f"{supervision}: no gradient for {missing}"

    # ranking only (no prior): everything except the log-variance branch, which gets none
    no_prior = batch.replace(mono_prior=None)
    grads = _grads(model, no_prior, LossConfig(supervision=supervision, hypotheses=HYP))
    for n in params:
        if n.startswith(MONO_ONLY):
            assert grads[n] is None or not grads[n].any(), n
        else:
            assert _has(grads[n]), f"{supervision} (rank only): no gradient for {n}"


def test_mono_loss_alone_trains_depth_and_variance_not_matching():
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY))
    batch = _batch()
    prep = model.prepare(batch)
    loss = mono_loss_multiscale(prep.ground.depth, prep.ground.logvar, batch.mono_prior)
    loss.backward()
    for n, p in model.named_parameters():
        if n.startswith("semantic.") or n == "log_inv_tau":
            assert p.grad is None, n                  # the prior says nothing about matching
        else:
            assert _has(p.grad), n                    # depth + variance, decoder, encoder


def test_frozen_dinov2_backbone_gets_no_gradient(tmp_path):
    torch.manual_seed(0)
    path = tmp_path / "dinov2_vits14_random.pth"
    torch.save(build_dinov2("dinov2_vits14").state_dict(), path)   # random init, offline
    model = CrossModel(ModelConfig(backbone="dinov2_vits14", weights=str(path), **TINY)).train()
    vit = model.encoder.vit
    assert not vit.training                                     # frozen ViT stays in eval mode
    assert all(not p.requires_grad for p in vit.parameters())
    trainable = [n for n, p in model.named_parameters() if p.requires_grad]
    assert not any(n.startswith("encoder.vit.") for n in trainable)
    before = {k: v.clone() for k, v in vit.state_dict().items()}

    batch = _batch(B=2)
    for sup in ("full", "weak_3dof"):
        grads = _grads(model, batch, LossConfig(supervision=sup, hypotheses=HYP))
        assert all(p.grad is None for p in vit.parameters())
        missing = [n for n in trainable if not _has(grads[n])]
        assert not missing, f"{sup}: no gradient for {missing}"

    # an optimiser step over all parameters leaves the backbone bit-identical
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    opt.step()
    for k, v in vit.state_dict().items():
        torch.testing.assert_close(v, before[k], rtol=0, atol=0)


@pytest.mark.parametrize("supervision", ["full", "weak_2dof", "weak_3dof"])
def test_structure_warmup_leaves_depth_to_the_monocular_loss(supervision):
    """rank_trains_depth False (the structure warm-up): the ranking term gives the depth branch
    no gradient, the matching heads the same gradient (the shared encoder and decoder lose the
    part that came through depth); the monocular term still trains depth and the loss value is
    unchanged. `at_step` applies it to the first N steps only."""
    torch.manual_seed(0)
    model = CrossModel(ModelConfig(**TINY)).train()
    no_prior = _batch().replace(mono_prior=None)
    cfg = LossConfig(supervision=supervision, hypotheses=HYP, structure_warmup_steps=3)
    assert not cfg.at_step(0).rank_trains_depth and not cfg.at_step(2).rank_trains_depth
    assert cfg.at_step(3) is cfg and cfg.at_step(3).rank_trains_depth
    plain, warm = _grads(model, no_prior, cfg.at_step(3)), _grads(model, no_prior, cfg.at_step(0))
    for n, g in plain.items():
        if n.startswith("structure.depth."):
            assert _has(g) and (warm[n] is None or not warm[n].any()), n
        elif n.startswith("semantic.") or n == "log_inv_tau":
            torch.testing.assert_close(warm[n], g, msg=n)
    a = training_loss(model, _batch(), cfg.at_step(0))["loss"]
    b = training_loss(model, _batch(), cfg.at_step(3))["loss"]
    assert float(a.detach()) == float(b.detach())
    warm = _grads(model, _batch(), cfg.at_step(0))
    assert all(_has(g) for n, g in warm.items() if n.startswith("structure.depth."))
