"""Exact training augmentations: each changes the images and the poses together, so the pair
stays a true pair with exact labels (no interpolation, no approximation).

- `pano_roll` (equirect ground only): roll the panorama by d whole columns to the right. A column
  u of an equirect image looks along camera azimuth 2 pi (u / W - 1/2) (right of forward), so
  the rolled image is the same camera turned by +2 pi d / W: yaw (true and initial) += 2 pi d / W.
  The mono prior rolls with the image; range depth does not change.
- `sat_rot90`: rotate the satellite tile by k quarter turns counter-clockwise (`torch.rot90` on
  the (row, col) axes) and describe the scene in a world frame turned by k * 90 deg about the
  tile centre c: every pose p = (x, y) becomes c + R(k 90 deg) (p - c) and its yaw gains
  k * 90 deg. For an even tile size the pixel grid maps onto itself, so the ortho camera (centre,
  mpp, north-up) is unchanged and the rotated tile is exactly what it would render.
- `mirror`: mirror the world east-west about the north-south line through the tile centre c:
  the tile flips along u (pixel u -> S - u, world x -> 2 c_x - x), every pose (x, y, yaw)
  becomes (2 c_x - x, y, pi - yaw), and the ground image, its mono prior and its labels flip
  left-right (u -> W - u): the mirrored camera sees the mirrored scene as the mirror image of
  the original picture. Exact for cameras whose `mirrors_exactly()` holds (equirect; pinhole
  and fisheye with the principal point at W / 2), refused for others. The one exact
  augmentation a front camera has (it cannot roll); mirrored towns drive on the other side.
- `color` (photometric, no geometry): brightness, contrast and saturation factors uniform in
  [1 - c, 1 + c], drawn for each ground image and each tile on its own and applied in
  torchvision ColorJitter's order with its clamping to [0, 1] (gray = ITU-R 601 luma). Poses,
  depth, priors and labels are untouched, so they stay exact.

Draws: one per sample of the global batch from a generator of (seed, step) (`augment_rows`),
so a step's augmentation is the same under any number of DDP processes and after `--resume`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from simworld.geometry import wrap_rad

from cross.data.batch import Batch
from cross.data.config import AugmentConfig
from cross.models.hypotheses import RowSlice, mirror_pose, uniform_rows

AUGMENT_STREAM = 0xA06   # keeps augmentation draws independent of the hypothesis draws


def augment_generator(seed: int, step: int, rank: int, local_batch: int, world: int) -> RowSlice:
    """The augmentation generator of one training step (rows of the global batch)."""
    s = int(np.random.SeedSequence([int(seed), int(step), AUGMENT_STREAM]).generate_state(1)[0])
    return RowSlice(torch.Generator().manual_seed(s), rank * local_batch, world * local_batch)


def rotate_pose(pose: torch.Tensor, centre: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """(B, 3) poses in a world frame turned by k (B,) quarter turns about centre (B, 2)."""
    a = k.to(pose.dtype) * (math.pi / 2)
    c, s = torch.cos(a), torch.sin(a)
    d = pose[:, :2] - centre
    xy = centre + torch.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], -1)
    return torch.cat([xy, wrap_rad(pose[:, 2:] + a[:, None])], -1)


def sat_rot90(batch: Batch, k: torch.Tensor) -> Batch:
    """Rotate every tile b by k[b] quarter turns (CCW) with its poses (module docstring)."""
    S = batch.sat.shape[-1]
    if S % 2:
        raise ValueError(f"sat_rot90 needs an even tile size, got {S}")
    out = {"sat": torch.stack([torch.rot90(t, int(kb), dims=(-2, -1))
                               for t, kb in zip(batch.sat, k)])}
    for key in ("pose_true", "pose_init"):
        if getattr(batch, key) is not None:
            out[key] = rotate_pose(getattr(batch, key), batch.sat_center, k)
    return batch.replace(**out)


def pano_roll(batch: Batch, shift: torch.Tensor) -> Batch:
    """Roll every panorama b right by shift[b] whole columns; yaws += 2 pi shift / W."""
    if not batch.ground_camera.wraps:
        raise ValueError("pano_roll needs equirect ground images")
    W = batch.ground.shape[-1]
    out = {}
    for key in ("ground", "mono_prior", "ground_depth"):
        if getattr(batch, key) is not None:
            out[key] = torch.stack([torch.roll(t, int(s), dims=-1)
                                    for t, s in zip(getattr(batch, key), shift)])
    dyaw = shift.to(batch.pose_true.dtype) * (2 * math.pi / W)
    for key in ("pose_true", "pose_init"):
        p = getattr(batch, key)
        if p is not None:
            out[key] = torch.cat([p[:, :2], wrap_rad(p[:, 2:] + dyaw[:, None])], -1)
    return batch.replace(**out)


# the fields that flip with the ground image / with the tile (exact labels included, so health
# figures and oracles read them where the images are)
_GROUND_IMAGES = ("ground", "mono_prior", "ground_depth", "ground_semantic", "ground_instance")
_SAT_IMAGES = ("sat", "sat_height", "sat_semantic")


def mirror(batch: Batch, flip: torch.Tensor) -> Batch:
    """Mirror the rows b with flip[b] (B,) bool east-west about their tile centres (module
    docstring): images flipped along their last axis, poses mirrored."""
    if not batch.ground_camera.mirrors_exactly():
        raise ValueError(f"data.augment.mirror: a flipped {batch.ground_camera.model} image is "
                         "not the mirrored camera's image (it needs the principal point at "
                         "u = W / 2 and no skew); switch mirror off for this dataset")
    out = {}
    for key in _GROUND_IMAGES + _SAT_IMAGES:
        t = getattr(batch, key)
        if t is not None:
            out[key] = torch.where(flip.view((-1,) + (1,) * (t.ndim - 1)).to(t.device),
                                   t.flip(-1), t)
    for key in ("pose_true", "pose_init"):
        p = getattr(batch, key)
        if p is not None:
            m = mirror_pose(p, batch.sat_center.to(p.dtype))
            out[key] = torch.where(flip[:, None].to(p.device), m, p)
    return batch.replace(**out)


LUMA = (0.299, 0.587, 0.114)   # ITU-R 601, as torchvision's rgb_to_grayscale


def jitter_colours(img: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """img (B, 3, H, W) RGB in [0, 1]; factors (B, 3) brightness, contrast, saturation (1: no
    change). Brightness scales, contrast blends with the image's mean gray, saturation with
    each pixel's gray; clamped to [0, 1] after each (torchvision's adjust_* functions)."""
    f = factors.to(img.dtype).view(-1, 3, 1, 1, 1).unbind(1)
    luma = torch.tensor(LUMA, dtype=img.dtype, device=img.device).view(1, 3, 1, 1)
    gray = lambda x: (x * luma).sum(1, keepdim=True)
    out = (img * f[0]).clamp(0, 1)
    mean = gray(out).mean((-2, -1), keepdim=True)
    out = ((out - mean) * f[1] + mean).clamp(0, 1)
    g = gray(out)
    return ((out - g) * f[2] + g).clamp(0, 1)


def augment_batch(batch: Batch, cfg: AugmentConfig, generator: RowSlice) -> Batch:
    """The configured augmentations of a training batch (a new dict; inputs are not modified).

    Draws (B, 2) uniforms: column 0 picks the panorama shift (any column), column 1 the number
    of quarter turns; then (B, 1) more: mirror or not; then (B, 6): the ground image's and the
    tile's colour factors. Disabled augmentations still consume their draw, so switching one
    off leaves the others' draws unchanged (and configs from before `mirror` / `color` existed
    draw what they drew: the later draws come after theirs).
    """
    B = batch.ground.shape[0]
    u = uniform_rows(generator, B, 2)
    u_mirror = uniform_rows(generator, B, 1)[:, 0]
    u_color = uniform_rows(generator, B, 6)
    out = batch
    if cfg.color > 0:
        factors = 1 + cfg.color * (2 * u_color - 1)
        out = out.replace(ground=jitter_colours(out.ground, factors[:, :3]),
                          **({} if out.sat is None else
                             {"sat": jitter_colours(out.sat, factors[:, 3:])}))
    if cfg.mirror:
        out = mirror(out, u_mirror < 0.5)
    if cfg.pano_roll and batch.ground_camera.wraps:
        W = batch.ground.shape[-1]
        out = pano_roll(out, (u[:, 0] * W).long().clamp_max(W - 1))
    if cfg.sat_rot90:
        out = sat_rot90(out, (u[:, 1] * 4).long().clamp_max(3))
    return out
