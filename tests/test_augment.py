"""Exact training augmentations (cross/train/augment.py): a ground pixel with its depth lands on
the same satellite content before and after every augmentation, on rendered data too."""

from __future__ import annotations

import math

import pytest
import torch

from simworld.geometry import EquirectCamera, PinholeCamera, ortho_project

from cross.data.batch import Batch
from cross.data.config import AugmentConfig
from cross.data.loader import collate
from cross.models.alignment import backproject, to_world
from cross.train.augment import (augment_batch, augment_generator, jitter_colours, mirror,
                                 pano_roll, sat_rot90)


def _batch(B=4, H=16, W=32, S=24, seed=0, camera=None):
    g = torch.Generator().manual_seed(seed)
    centre = torch.randn(B, 2, generator=g, dtype=torch.float64) * 30
    pose = torch.cat([centre + torch.rand(B, 2, generator=g, dtype=torch.float64) * 8 - 4,
                      (torch.rand(B, 1, generator=g, dtype=torch.float64) - 0.5) * 6], 1)
    return Batch(ground=torch.rand(B, 3, H, W, generator=g),
                 ground_camera=camera or EquirectCamera(W, H),
                 mono_prior=torch.rand(B, 1, H, W, generator=g) + 0.5,
                 sat=torch.rand(B, 3, S, S, generator=g), sat_center=centre,
                 sat_mpp=torch.full((B,), 0.5, dtype=torch.float64),
                 cam_height=torch.full((B,), 2.5, dtype=torch.float64),
                 pose_true=pose, pose_init=pose + torch.tensor([1.0, -2.0, 0.3], dtype=torch.float64))


def _tile_pixels(batch, uv, depth):
    """Satellite pixels (B, N, 2) of ground pixels uv (B, N, 2) with range depth (B, N)."""
    H, W = batch.ground.shape[-2:]
    cam = backproject(uv, depth, batch.ground_camera)
    world = to_world(cam, batch.pose_true[:, None], batch.cam_height)[:, 0]
    S = batch.sat.shape[-1]
    return ortho_project(world[..., :2], batch.sat_center[:, None], S, batch.sat_mpp[:, None])


def _bilinear(img, uv):
    """Sample (B, C, S, S) at continuous pixels (B, N, 2) (SPEC convention)."""
    S = img.shape[-1]
    grid = (2 * uv / S - 1).view(uv.shape[0], -1, 1, 2).to(img.dtype)
    return torch.nn.functional.grid_sample(img, grid, align_corners=False)[..., 0]


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_sat_rot90_moves_every_ground_point_with_the_tile(k):
    b = _batch()
    B = b.ground.shape[0]
    g = torch.Generator().manual_seed(1)
    uv = torch.rand(B, 50, 2, generator=g, dtype=torch.float64) * torch.tensor([32.0, 16.0])
    depth = torch.rand(B, 50, generator=g, dtype=torch.float64) * 4 + 1
    before = _tile_pixels(b, uv, depth)
    a = sat_rot90(b, torch.full((B,), k))
    after = _tile_pixels(a, uv, depth)
    # the same ground point reads the same tile content, exactly where rot90 moved it
    S = b.sat.shape[-1]
    want = before.clone()
    for _ in range(k):   # one CCW quarter turn: (u, v) -> (v, S - u)
        want = torch.stack([want[..., 1], S - want[..., 0]], -1)
    assert torch.allclose(after, want, atol=1e-9)
    inside = ((before > 1) & (before < S - 1)).all(-1)
    assert inside.sum() > 20
    va, vb = _bilinear(a.sat, after), _bilinear(b.sat, before)
    assert torch.allclose(va[..., inside[0]][0], vb[..., inside[0]][0], atol=1e-5)
    assert torch.equal(a.sat_center, b.sat_center)
    d = (a.pose_init - a.pose_true)[:, :2].norm(dim=-1)
    assert torch.allclose(d, (b.pose_init - b.pose_true)[:, :2].norm(dim=-1))


@pytest.mark.parametrize("shift", [0, 1, 7, 31])
def test_pano_roll_is_the_same_camera_turned(shift):
    b = _batch()
    B, W = b.ground.shape[0], b.ground.shape[-1]
    g = torch.Generator().manual_seed(2)
    uv = torch.rand(B, 40, 2, generator=g, dtype=torch.float64) * torch.tensor([32.0, 16.0])
    depth = torch.rand(B, 40, generator=g, dtype=torch.float64) * 5 + 1
    a = pano_roll(b, torch.full((B,), shift))
    uv_rolled = torch.stack([torch.remainder(uv[..., 0] + shift, W), uv[..., 1]], -1)
    assert torch.allclose(_tile_pixels(a, uv_rolled, depth), _tile_pixels(b, uv, depth),
                          atol=1e-9)
    assert torch.equal(a.ground[..., shift % W], b.ground[..., 0])
    assert torch.equal(a.mono_prior[..., shift % W], b.mono_prior[..., 0])
    dyaw = (a.pose_init - a.pose_true)[:, 2]
    dyaw0 = (b.pose_init - b.pose_true)[:, 2]
    assert torch.allclose(torch.remainder(dyaw - dyaw0 + math.pi, 2 * math.pi) - math.pi,
                          torch.zeros(B, dtype=torch.float64), atol=1e-9)


def _pinhole(W=32, H=16, cx=None):
    K = PinholeCamera.from_fov(W, H, 80.0).K.copy()
    if cx is not None:
        K[0, 2] = cx
    return PinholeCamera.stack([PinholeCamera(W, H, K)] * 4)


@pytest.mark.parametrize("camera", ["equirect", "pinhole"])
def test_mirror_is_the_mirrored_world(camera):
    """A ground pixel u with its depth, flipped to W - u in the mirrored sample, lands on the
    tile pixel S - u_t where it landed before: the same satellite content, every row."""
    b = _batch(camera=None if camera == "equirect" else _pinhole())
    B, W, S = b.ground.shape[0], b.ground.shape[-1], b.sat.shape[-1]
    g = torch.Generator().manual_seed(3)
    uv = torch.rand(B, 60, 2, generator=g, dtype=torch.float64) * torch.tensor([32.0, 16.0])
    depth = torch.rand(B, 60, generator=g, dtype=torch.float64) * 4 + 1
    before = _tile_pixels(b, uv, depth)
    a = mirror(b, torch.ones(B, dtype=torch.bool))
    after = _tile_pixels(a, torch.stack([W - uv[..., 0], uv[..., 1]], -1), depth)
    assert torch.allclose(after, torch.stack([S - before[..., 0], before[..., 1]], -1),
                          atol=1e-9)
    inside = ((before > 1) & (before < S - 1)).all(-1)
    assert inside.sum() > 20
    va, vb = _bilinear(a.sat, after), _bilinear(b.sat, before)
    assert torch.allclose(va[0][..., inside[0]], vb[0][..., inside[0]], atol=1e-5)
    # the image content moves with the pixels; the initial pose stays as far from the truth
    assert torch.equal(a.ground[..., 0], b.ground[..., W - 1])
    assert torch.equal(a.mono_prior, b.mono_prior.flip(-1))
    d = (a.pose_init - a.pose_true)[:, :2].norm(dim=-1)
    assert torch.allclose(d, (b.pose_init - b.pose_true)[:, :2].norm(dim=-1))
    # rows not drawn stay as they are
    half = mirror(b, torch.tensor([True, False, True, False]))
    assert torch.equal(half.ground[1], b.ground[1]) and torch.equal(half.pose_true[3], b.pose_true[3])
    assert torch.equal(half.sat[2], a.sat[2]) and torch.equal(half.pose_true[2], a.pose_true[2])


def test_mirror_refuses_an_off_centre_principal_point():
    b = _batch(camera=_pinhole(cx=17.0))
    with pytest.raises(ValueError, match="augment.mirror.*principal point"):
        mirror(b, torch.ones(4, dtype=torch.bool))
    assert _pinhole().mirrors_exactly() and EquirectCamera(32, 16).mirrors_exactly()


def test_mirror_keeps_the_draws_of_the_other_augmentations():
    b = _batch(B=8)
    both = AugmentConfig(pano_roll=True, sat_rot90=True)
    one = augment_batch(b, both, augment_generator(0, 5, 0, 8, 1))
    three = augment_batch(b, AugmentConfig(pano_roll=True, sat_rot90=True, mirror=True),
                          augment_generator(0, 5, 0, 8, 1))
    flipped = (three.ground != one.ground).flatten(1).any(-1)
    assert 0 < int(flipped.sum()) < 8      # about half the rows, the others as before
    assert torch.equal(three.pose_true[~flipped], one.pose_true[~flipped])


def test_jitter_colours_by_hand():
    """Brightness, contrast (mean gray), saturation (pixel gray), clamped after each, on a
    two-pixel image computed by hand."""
    img = torch.tensor([[[[0.2, 0.8]], [[0.4, 0.6]], [[0.6, 0.1]]]], dtype=torch.float64)
    got = jitter_colours(img, torch.tensor([[1.5, 0.5, 2.0]]))
    luma = lambda p: 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]
    px = [[min(1.0, 1.5 * img[0, c, 0, i].item()) for c in range(3)] for i in range(2)]
    m = (luma(px[0]) + luma(px[1])) / 2
    px = [[min(1.0, max(0.0, 0.5 * v + 0.5 * m)) for v in p] for p in px]
    px = [[min(1.0, max(0.0, 2.0 * v - 1.0 * luma(p))) for v in p] for p in px]
    want = torch.tensor(px, dtype=torch.float64).T.reshape(1, 3, 1, 2)
    assert torch.allclose(got, want, atol=1e-12)
    assert torch.allclose(jitter_colours(img, torch.ones(1, 3)), img, atol=1e-15)   # factors 1


def test_color_jitter_changes_colours_only_and_keeps_the_other_draws():
    b = _batch(B=8)
    geo = AugmentConfig(pano_roll=True, sat_rot90=True, mirror=True)
    plain = augment_batch(b, geo, augment_generator(0, 5, 0, 8, 1))
    col = augment_batch(b, geo.model_copy(update={"color": 0.4}), augment_generator(0, 5, 0, 8, 1))
    for key in ("pose_true", "pose_init", "mono_prior"):
        assert torch.equal(getattr(col, key), getattr(plain, key))
    for key in ("ground", "sat"):
        a, c = getattr(plain, key), getattr(col, key)
        assert (a != c).flatten(1).any(-1).all() and c.min() >= 0 and c.max() <= 1
    assert not torch.equal(col.ground[0] / plain.ground[0].clamp_min(1e-3),
                           col.ground[1] / plain.ground[1].clamp_min(1e-3))
    with pytest.raises(ValueError):
        AugmentConfig(color=1.5)


def test_augment_batch_is_a_function_of_seed_and_step_and_leaves_inputs_alone():
    b = _batch(B=8)
    cfg = AugmentConfig(pano_roll=True, sat_rot90=True)
    copy = {k: v.clone() for k, v in b.tensors().items()}
    one = augment_batch(b, cfg, augment_generator(0, 5, 0, 8, 1))
    two = augment_batch(b, cfg, augment_generator(0, 5, 0, 8, 1))
    assert all(torch.equal(v, two.tensors()[k]) for k, v in one.tensors().items())
    assert all(torch.equal(v, copy[k]) for k, v in b.tensors().items())
    # two DDP processes with 4 rows each get the rows one process gets
    halves = [augment_batch(b.index(slice(r * 4, (r + 1) * 4)), cfg,
                            augment_generator(0, 5, r, 4, 2))
              for r in (0, 1)]
    assert torch.equal(torch.cat([h.ground for h in halves]), one.ground)
    assert torch.equal(torch.cat([h.pose_true for h in halves]), one.pose_true)
    other = augment_batch(b, cfg, augment_generator(0, 6, 0, 8, 1))
    assert not torch.equal(other.pose_true, one.pose_true)


def test_rendered_ground_classes_still_land_on_their_satellite_class(tiny_dataset):
    """Lift static ground pixels with the exact range; the share that lands on the satellite's
    class is the same before and after a roll and a quarter turn (labels moved like images)."""
    from cross.data.loader import CrossViewDataset
    ds = CrossViewDataset(tiny_dataset, "train")
    b = collate([ds[i] for i in range(4)])
    b = b.replace(**{k: v.double() for k, v in b.tensors().items() if v.is_floating_point()})
    B, _, H, W = b.ground.shape
    S = b.sat.shape[-1]
    # carry the labels through the augmentation as image channels
    b.ground = torch.cat([b.ground, b.ground_semantic[:, None].double(),
                             b.ground_depth], 1)
    b.sat = torch.cat([b.sat, b.sat_semantic[:, None].double()], 1)

    def share(batch):
        v, u = torch.meshgrid(torch.arange(H // 2, H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
        uv = torch.stack([u, v], -1).reshape(1, -1, 2).expand(B, -1, -1).double()
        rows, cols = v.long().flatten(), u.long().flatten()
        cls = batch.ground[:, 3, rows, cols]
        rng = batch.ground[:, 4, rows, cols]
        ok = (rng > 0) & (cls > 0) & (cls < 6)
        px = _tile_pixels(batch, uv, rng.clamp_min(1e-3)).floor().long()
        inside = ((px >= 0) & (px < S)).all(-1) & ok
        sat_cls = batch.sat[torch.arange(B)[:, None], 3, px[..., 1].clamp(0, S - 1),
                               px[..., 0].clamp(0, S - 1)]
        return float((sat_cls == cls)[inside].double().mean()), int(inside.sum())

    base, n = share(b)
    assert n > 500 and base > 0.8
    rolled = sat_rot90(pano_roll(b, torch.tensor([3, 10, 0, 17])), torch.tensor([1, 2, 3, 0]))
    assert share(rolled)[0] == pytest.approx(base, abs=0.005)
    mirrored = mirror(rolled, torch.tensor([True, False, True, True]))
    assert share(mirrored)[0] == pytest.approx(base, abs=0.005)


def test_rendered_pinhole_classes_land_on_their_class_after_a_mirror(tiny_pinhole_dataset):
    """The same property for a rendered front camera (pinhole, z-depth)."""
    from cross.data.loader import CrossViewDataset
    ds = CrossViewDataset(tiny_pinhole_dataset, "train")
    b = collate([ds[i] for i in range(4)])
    b = b.replace(**{k: v.double() for k, v in b.tensors().items() if v.is_floating_point()})
    B, _, H, W = b.ground.shape
    S = b.sat.shape[-1]
    assert b.ground_camera.mirrors_exactly()

    def share(batch):
        v, u = torch.meshgrid(torch.arange(H // 2, H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
        uv = torch.stack([u, v], -1).reshape(1, -1, 2).expand(B, -1, -1).double()
        rows, cols = v.long().flatten(), u.long().flatten()
        cls = batch.ground_semantic[:, rows, cols]
        z = batch.ground_depth[:, 0, rows, cols]
        ok = (z > 0) & (cls > 0) & (cls < 6)
        px = _tile_pixels(batch, uv, z.clamp_min(1e-3)).floor().long()
        inside = ((px >= 0) & (px < S)).all(-1) & ok
        sat_cls = batch.sat_semantic[torch.arange(B)[:, None], px[..., 1].clamp(0, S - 1),
                                     px[..., 0].clamp(0, S - 1)]
        return float((sat_cls == cls)[inside].double().mean()), int(inside.sum())

    base, n = share(b)
    assert n > 200 and base > 0.8
    m = mirror(b, torch.ones(B, dtype=torch.bool))
    assert torch.equal(m.ground_semantic, b.ground_semantic.flip(-1))
    assert share(m)[0] == pytest.approx(base, abs=0.005)


def test_enabled_is_any_field_off_its_default():
    """The trainer augments a batch only when `enabled`: every field, named or added later."""
    assert not AugmentConfig().enabled
    for k, v in {"pano_roll": True, "sat_rot90": True, "mirror": True, "color": 0.2}.items():
        assert AugmentConfig(**{k: v}).enabled, k
    assert set(AugmentConfig.model_fields) == {"pano_roll", "sat_rot90", "mirror", "color"}
