"""The GT hypothesis projects the rendered true depth onto the true satellite pixels.

For every ground pixel of a rendered tiny-dataset sample with valid depth on a surface that is
visible from above (road, developed, terrain), the model's own alignment path
(`backproject` -> `to_world` under pose_true -> `SatelliteTarget.project`) gives a satellite
pixel. It is checked three ways:

1. against the exact location: the same pixel back-projected in float64 with the camera
   objects of the sample's meta.json (native resolution, `ground_T_world_cam`) and the 3D
   point's world xy pushed through the tile's `OrthoCamera`: mean error << one pixel;
2. against the rendered satellite tile itself (independent of all camera code): the class at
   the projected pixel equals the ground pixel's class, and `sat_height` equals the point's
   world z (the satellite sees the same surface);
3. the best sub-pixel shift of the projection (the one that best explains sat_height and the
   classes) is within half a pixel of zero, and a shift of one pixel is measurably worse, so
   (2) has the power to see a pixel-convention error.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from simworld.classes import DEVELOPED, ROAD, TERRAIN, VEHICLE
from simworld.geometry import (
    ground_camera_from_meta, ground_T_world_cam, ortho_camera_from_meta, pixel_to_grid,
    transform_points,
)

from cross.models.alignment import SatelliteTarget, backproject, to_world

VISIBLE_FROM_ABOVE = (ROAD, DEVELOPED, TERRAIN)
MAX_DEPTH_M = 40.0


def _project(it):
    """(ground pixel centres (M, 2), class (M,), world points (M, 3), sat uv (M, 2)) of the
    visible-from-above ground pixels inside the tile, via the model's alignment code."""
    H, W = it.ground.shape[-2:]
    S = it.sat.shape[-1]
    sem, dep = it.ground_semantic[0].long(), it.ground_depth[0, 0]
    ok = (dep > 0) & (dep < MAX_DEPTH_M) & torch.isin(sem, torch.tensor(VISIBLE_FROM_ABOVE))
    vv, uu = ok.nonzero(as_tuple=True)
    uv = torch.stack([uu + 0.5, vv + 0.5], -1).float()
    pts = backproject(uv[None], dep[vv, uu][None], it.ground_camera)
    world = to_world(pts, it.pose_true[:, None], it.cam_height)[0, 0]
    target = SatelliteTarget([], [], it.sat_center, it.sat_mpp, S)
    suv, inside = target.project(world[None, None])
    suv, inside = suv[0, 0], inside[0, 0]
    return uv[inside], sem[vv, uu][inside], world[inside], suv[inside]


def _exact_sat_uv(meta, uv, W, H, depth_at):
    """Float64 reference: native camera from meta.json, pose from meta, OrthoCamera."""
    from simworld.dataset.layout import pose_of
    cam = ground_camera_from_meta(meta["ground"])
    sx, sy = cam.width / W, cam.height / H
    uv_native = uv.double().numpy() * np.array([sx, sy])      # same point, native pixels
    p_cam = cam.unproject(uv_native, depth_at.double().numpy())
    x, y, z, yaw = pose_of(meta)
    world = transform_points(ground_T_world_cam(x, y, z, yaw), p_cam)
    return ortho_camera_from_meta(meta["satellite"]).project(world[:, :2]), world


def _sample(grid_map, suv, S, shift=(0.0, 0.0)):
    """Bilinear samples (SPEC convention) of (1, C, S, S) at satellite pixels (M, 2) + shift."""
    g = pixel_to_grid(suv + torch.tensor(shift, dtype=suv.dtype), S, S).view(1, -1, 1, 2)
    return F.grid_sample(grid_map, g, mode="bilinear", padding_mode="border",
                         align_corners=False)[0, :, :, 0].T


@pytest.fixture(scope="module")
def samples(tiny_dataset):
    from cross.data.loader import CrossViewDataset, collate
    ds = CrossViewDataset(tiny_dataset, "train")
    return [(ds.metas[i], collate([ds[i]])) for i in range(len(ds))]


def test_gt_hypothesis_projects_true_depth_onto_true_satellite_pixels(samples):
    for meta, it in samples:
        sid = it.sample_id[0]
        H, W = it.ground.shape[-2:]
        S = it.sat.shape[-1]
        uv, cls, world, suv = _project(it)
        assert len(uv) > 1000, sid

        # 1. exact location of the same 3D point through the ortho camera
        dep = it.ground_depth[0, 0][(uv[:, 1] - 0.5).long(), (uv[:, 0] - 0.5).long()]
        exact_uv, exact_world = _exact_sat_uv(meta, uv, W, H, dep)
        err = np.linalg.norm(suv.double().numpy() - exact_uv, axis=-1)
        assert err.mean() < 0.05 and err.max() < 0.2, (sid, err.mean(), err.max())
        np.testing.assert_allclose(world.double().numpy(), exact_world, atol=2e-3)

        # 2. the rendered satellite sees the same surface there
        ij = suv.floor().long().clamp(0, S - 1)
        s_cls = it.sat_semantic[0].long()[ij[:, 1], ij[:, 0]]
        s_h = it.sat_height[0, 0][ij[:, 1], ij[:, 0]]
        static = s_cls != VEHICLE          # parked cars differ between the two captures
        assert static.float().mean() > 0.5, sid
        agree = (s_cls[static] == cls[static]).float().mean().item()
        assert agree > 0.95, (sid, agree)
        dz = (s_h[static] - world[static, 2]).abs()
        assert dz.median() < 0.02 and (dz < 0.1).float().mean() > 0.9, (sid, dz.median())


def test_projection_has_no_subpixel_offset(samples):
    """Best shift of the projected pixels explaining sat_height + classes: |shift| <= 0.5 px."""
    shifts = [(dx, dy) for dx in np.arange(-1.5, 1.51, 0.5) for dy in np.arange(-1.5, 1.51, 0.5)]
    costs = []                                                    # (samples, shifts)
    for meta, it in samples:
        S = it.sat.shape[-1]
        uv, cls, world, suv = _project(it)
        pick = torch.randperm(len(suv), generator=torch.Generator().manual_seed(0))[:4000]
        cls, world, suv = cls[pick], world[pick], suv[pick]
        onehot = F.one_hot(it.sat_semantic.long(), 8).permute(0, 3, 1, 2).float()
        static = 1.0 - onehot[:, VEHICLE: VEHICLE + 1]
        maps = torch.cat([it.sat_height, onehot, static], 1)    # (1, 10, S, S)

        def cost(shift):
            s = _sample(maps, suv, S, shift)
            keep = s[:, -1] > 0.999                                      # away from vehicles
            dz = (s[keep, 0] - world[keep, 2]).abs().clamp(max=0.5)
            miss = 1.0 - s[keep, 1:9].gather(1, cls[keep, None])[:, 0]
            return (dz.mean() + miss.mean()).item()

        costs.append([cost(s) for s in shifts])
    costs = np.array(costs)
    best = np.array(shifts)[costs.argmin(1)]
    assert np.abs(best).max() <= 0.5, best                         # every sample
    total = costs.sum(0)
    assert shifts[int(total.argmin())] == (0.0, 0.0), shifts[int(total.argmin())]
    one_px = [shifts.index(s) for s in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))]
    # the check has power: one pixel off is clearly worse than the model's projection
    assert total[one_px].min() > 1.2 * total[shifts.index((0.0, 0.0))], total
