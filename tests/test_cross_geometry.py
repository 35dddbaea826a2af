"""3D-grounded alignment: known 3D points land on their satellite / reference pixels."""

import math

import numpy as np
import pytest
import torch

from simworld.geometry import (
    EquirectCamera, PinholeCamera, equirect_project, ortho_project, ortho_unproject,
    pinhole_project, world_to_ground_cam,
)

from cross.models.alignment import (
    GroundTarget, SatelliteTarget, align, backproject, sample_maps, to_world,
)
from cross.models.matching import score_hypotheses
from cross.models.nodes import Nodes

S, MPP = 64, 0.5
CENTER = torch.tensor([[100.0, -50.0]], dtype=torch.float64)
W, H = 64, 32
K = torch.tensor([[[32.0, 0.0, 32.0], [0.0, 32.0, 16.0], [0.0, 0.0, 1.0]]], dtype=torch.float64)
CAM_Z = torch.tensor([1.6], dtype=torch.float64)


def _sat_value_map():
    """Stride-1 satellite map whose value at pixel (row i, col j) is i * S + j."""
    return torch.arange(S * S, dtype=torch.float64).view(1, 1, S, S)


def _node_from_world(P, pose, model):
    """Ground pixel and depth of world point P (3,) seen from pose (x, y, yaw)."""
    x, y, yaw = (torch.tensor([v], dtype=torch.float64) for v in pose)
    cam = world_to_ground_cam(P.view(1, 1, 3), x, y, CAM_Z, yaw)   # (1, 1, 3)
    if model == "pinhole":
        uv, z = pinhole_project(cam, K[:, None])
        return uv, z, W, H
    uv, rng = equirect_project(cam, 2 * H, H)
    return uv, rng, 2 * H, H


def test_pinhole_hand_case_yaw_90():
    # camera at the tile centre looking north: a point 10 m ahead, 2 m right, on the ground
    uv = torch.tensor([[[32.0 + 32.0 * 2 / 10, 16.0 + 32.0 * 1.6 / 10]]], dtype=torch.float64)
    pts = backproject(uv, torch.tensor([[10.0]], dtype=torch.float64), PinholeCamera(W, H, K))
    pose = torch.tensor([[[100.0, -50.0, math.pi / 2]]], dtype=torch.float64)
    world = to_world(pts, pose, CAM_Z)
    torch.testing.assert_close(world[0, 0, 0], torch.tensor([102.0, -40.0, 0.0], dtype=torch.float64))
    target = SatelliteTarget([], [], CENTER, torch.tensor([MPP], dtype=torch.float64), S)
    uv_sat, inside = target.project(world)
    # u = S/2 + 2 / 0.5 = 36, v = S/2 - 10 / 0.5 = 12
    torch.testing.assert_close(uv_sat[0, 0, 0], torch.tensor([36.0, 12.0], dtype=torch.float64))
    assert inside.all()


@pytest.mark.parametrize("model", ["pinhole", "equirect"])
@pytest.mark.parametrize("yaw_deg", [0.0, 37.0, 90.0, -135.0, 180.0])
def test_node_on_known_point_lands_on_its_satellite_pixel(model, yaw_deg):
    yaw = math.radians(yaw_deg)
    pose = (103.0, -47.0, yaw)
    # a world point at a satellite pixel centre, 8 m ahead and 1.5 m right of the camera
    fwd, right = np.array([math.cos(yaw), math.sin(yaw)]), np.array([math.sin(yaw), -math.cos(yaw)])
    xy = np.array(pose[:2]) + 8.0 * fwd + 1.5 * right
    pix = np.floor(ortho_project(xy, CENTER[0].numpy(), S, MPP)) + 0.5
    xy = ortho_unproject(pix, CENTER[0].numpy(), S, MPP)
    P = torch.tensor([xy[0], xy[1], 0.3], dtype=torch.float64)
    uv, depth, w, h = _node_from_world(P, pose, model)
    pts = backproject(uv, depth, PinholeCamera(w, h, K) if model == "pinhole" else EquirectCamera(w, h))
    world = to_world(pts, torch.tensor([[pose]], dtype=torch.float64), CAM_Z)
    torch.testing.assert_close(world[0, 0, 0], P)
    target = SatelliteTarget([_sat_value_map()], [torch.zeros(1, 1, S, S, dtype=torch.float64)],
                             CENTER, torch.tensor([MPP], dtype=torch.float64), S)
    uv_sat, _ = target.project(world)
    expected = ortho_project(P[:2].view(1, 2), CENTER, S, MPP)[0]
    torch.testing.assert_close(uv_sat[0, 0, 0], expected)
    emb, _ = align(target, world)
    j, i = int(pix[0]), int(pix[1])
    assert emb[0, 0, 0, 0, 0].item() == pytest.approx(i * S + j)


def test_ground_to_ground_projection_hits_known_pixel():
    # reference pinhole at (0, 0, 1.6) looking east; P 10 m ahead, 2 m right, 1 m below
    ref = GroundTarget([], [], torch.tensor([[0.0, 0.0, 0.0]], dtype=torch.float64), CAM_Z,
                       PinholeCamera(W, H, K))
    P = torch.tensor([10.0, -2.0, 0.6], dtype=torch.float64)
    query = (4.0, 6.0, math.radians(-60.0))
    uv, depth, w, h = _node_from_world(P, query, "pinhole")
    world = to_world(backproject(uv, depth, PinholeCamera(w, h, K)),
                     torch.tensor([[query]], dtype=torch.float64), CAM_Z)
    uv_ref, visible = ref.project(world)
    torch.testing.assert_close(uv_ref[0, 0, 0], torch.tensor([38.4, 19.2], dtype=torch.float64))
    assert visible.all()
    # a point behind the reference is not visible
    behind = torch.tensor([[[[-5.0, 0.0, 1.0]]]], dtype=torch.float64)
    assert not ref.project(behind)[1].any()


def test_equirect_sampling_wraps_at_the_seam():
    Wm, Hm = 8, 4
    m = torch.arange(Wm, dtype=torch.float64).view(1, 1, 1, Wm).expand(1, 1, Hm, Wm)
    uv = torch.tensor([[[0.25, 2.0], [7.75, 2.0], [-0.25, 2.0], [8.25, 2.0]]], dtype=torch.float64)
    out = sample_maps([m], uv, Wm, Hm, wrap=True)[0][0, :, 0]
    # u = 0.25: 3/4 of column 0 (centre 0.5), 1/4 of column 7 (centre -0.5 after wrapping)
    torch.testing.assert_close(out, torch.tensor([1.75, 5.25, 5.25, 1.75], dtype=torch.float64))
    # a smooth periodic map is sampled continuously across u = 0 = W (at half resolution too)
    Wf, Hf = 64, 32
    u = torch.arange(Wf, dtype=torch.float64) + 0.5
    smooth = torch.sin(2 * math.pi * u / Wf).view(1, 1, 1, Wf).expand(1, 1, Hf, Wf)
    half = torch.nn.functional.avg_pool2d(smooth, 2)
    eps = torch.tensor([[[Wf - 1e-3, 10.0], [1e-3, 10.0]]], dtype=torch.float64)
    for mp in (smooth, half):
        a, b = sample_maps([mp], eps, Wf, Hf, wrap=True)[0][0, :, 0]
        assert abs(a.item() - b.item()) < 1e-3
        assert abs(a.item()) < 0.06


def test_chunked_scores_equal_unchunked():
    g = torch.Generator().manual_seed(0)
    B, N, E, Kh = 2, 12, 4, 37
    nodes = Nodes(uv=torch.rand(B, N, 2, generator=g) * torch.tensor([W, H]),
                  emb=torch.randn(B, N, E, generator=g), rel=torch.randn(B, N, generator=g),
                  depth=2 + 10 * torch.rand(B, N, generator=g), scale=torch.zeros(N).long())
    Kf = K.float().expand(B, 3, 3)
    pts = backproject(nodes.uv, nodes.depth, PinholeCamera(W, H, Kf))
    target = SatelliteTarget([torch.randn(B, E, S // l, S // l, generator=g) for l in (1, 2, 4, 8)],
                             [torch.randn(B, 1, S // l, S // l, generator=g) for l in (1, 2, 4, 8)],
                             torch.zeros(B, 2), torch.full((B,), MPP), S)
    poses = torch.randn(B, Kh, 3, generator=g) * torch.tensor([5.0, 5.0, 3.0])
    cz = torch.full((B,), 1.6)
    m1, ml1 = score_hypotheses(nodes, pts, cz, target, poses, chunk_size=7)
    m2, ml2 = score_hypotheses(nodes, pts, cz, target, poses, chunk_size=1000)
    torch.testing.assert_close(m1, m2)
    torch.testing.assert_close(ml1, ml2)
    # and per sample: batching does not mix samples
    m3, _ = score_hypotheses(nodes.index(torch.tensor([1])), pts[1:], cz[1:],
                             target.index(torch.tensor([1])), poses[1:], chunk_size=5)
    torch.testing.assert_close(m3[0], m1[1])


def test_equirect_reference_projection():
    ref = GroundTarget([], [], torch.tensor([[0.0, 0.0, math.pi / 2]], dtype=torch.float64), CAM_Z,
                       EquirectCamera(64, 32))
    # north of a camera looking north: straight ahead at the horizon -> (W/2, H/2)
    # east of it: 90 deg to the right -> u = 3W/4; south: the seam u = 0 = W
    world = torch.tensor([[[[0.0, 10.0, 1.6], [10.0, 0.0, 1.6], [0.0, -10.0, 1.6]]]],
                         dtype=torch.float64)
    uv, ok = ref.project(world)
    torch.testing.assert_close(uv[0, 0, :2], torch.tensor([[32.0, 16.0], [48.0, 16.0]],
                                                           dtype=torch.float64))
    assert min(uv[0, 0, 2, 0].item(), 64 - uv[0, 0, 2, 0].item()) < 1e-9 and ok.all()
