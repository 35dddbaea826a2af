"""Oracle localization: with perfect depth and class embeddings, search recovers the pose.

A synthetic world: a 64 m satellite tile (1 m / px) whose class map is a Voronoi partition
into static classes plus a few vehicles; one-hot class embeddings; reliability high for
static classes and low for void / vehicle. Ground nodes are known 3D points (with exact
depth) seen by a pinhole or an equirect camera at a known pose, some of them transient
vehicles that are not in the satellite view.
"""

import math

import pytest
import torch
import torch.nn.functional as F

from simworld.geometry import (
    EquirectCamera, PinholeCamera, equirect_project, pinhole_project, world_to_ground_cam,
)

from cross.models.alignment import SatelliteTarget, backproject
from cross.models.hypotheses import grid_step
from cross.models.inference import search_c2f, search_exhaustive
from cross.models.matching import score_hypotheses
from cross.models.nodes import Nodes

S, MPP, E = 64, 1.0, 8
STATIC_REL, TRANSIENT_REL = 3.0, -4.0
W, H = 64, 32
K = torch.tensor([[32.0, 0.0, 32.0], [0.0, 32.0, 16.0], [0.0, 0.0, 1.0]]).view(1, 3, 3)
CAM_Z = torch.tensor([1.6])
TRUE = torch.tensor([[3.0, -2.0, 0.7]])
INIT = TRUE + torch.tensor([[4.0, -3.0, 0.3]])


def _world(gen):
    seeds = torch.rand(40, 2, generator=gen) * S
    cls = torch.randint(1, 6, (40,), generator=gen)
    jj, ii = torch.meshgrid(torch.arange(S) + 0.5, torch.arange(S) + 0.5, indexing="xy")
    d = (jj[..., None] - seeds[:, 0]) ** 2 + (ii[..., None] - seeds[:, 1]) ** 2
    class_map = cls[d.argmin(-1)]                                  # (S, S) ids 1..5
    for _ in range(4):                                             # parked vehicles
        r, c = torch.randint(4, S - 6, (2,), generator=gen)
        class_map[r: r + 2, c: c + 4] = 6
    return class_map


def _rel_of(cls):
    static = (cls >= 1) & (cls <= 5)
    return torch.where(static, torch.tensor(STATIC_REL), torch.tensor(TRANSIENT_REL))


def _target(class_map):
    onehot = F.one_hot(class_map, E).permute(2, 0, 1)[None].float()
    rel = _rel_of(class_map)[None, None].float()
    embs = [onehot if l == 1 else F.avg_pool2d(onehot, l) for l in (1, 2, 4, 8)]
    rels = [rel if l == 1 else F.avg_pool2d(rel, l) for l in (1, 2, 4, 8)]
    return SatelliteTarget(embs, rels, torch.zeros(1, 2), torch.tensor([MPP]), S)


def _nodes(class_map, model, gen, n=64):
    x, y, yaw = TRUE[0]
    if model == "pinhole":
        az = (torch.rand(n, generator=gen) - 0.5) * math.radians(80)    # within the FOV
    else:
        az = (torch.rand(n, generator=gen) - 0.5) * 2 * math.pi
    dist = 4 + 16 * torch.rand(n, generator=gen)
    ang = yaw - az                                       # azimuth to the right of the axis
    P = torch.stack([x + dist * torch.cos(ang), y + dist * torch.sin(ang), torch.zeros(n)], -1)
    uv_sat = torch.stack([S / 2 + P[:, 0] / MPP, S / 2 - P[:, 1] / MPP], -1)
    cls = class_map[uv_sat[:, 1].long().clamp(0, S - 1), uv_sat[:, 0].long().clamp(0, S - 1)]
    cls[:6] = 6                                          # transient vehicles seen on the ground
    cam = world_to_ground_cam(P[None], TRUE[:, 0], TRUE[:, 1], CAM_Z, TRUE[:, 2])  # (1, n, 3)
    if model == "pinhole":
        uv, depth = pinhole_project(cam, K[:, None])
        w, h = W, H
    else:
        uv, depth = equirect_project(cam, 2 * H, H)
        w, h = 2 * H, H
    nodes = Nodes(uv, F.one_hot(cls, E)[None].float(), _rel_of(cls)[None].float(), depth,
                  torch.zeros(n, dtype=torch.long))
    cam = PinholeCamera(w, h, K) if model == "pinhole" else EquirectCamera(w, h)
    return nodes, backproject(uv, depth, cam)


@pytest.mark.parametrize("model", ["pinhole", "equirect"])
def test_oracle_search_recovers_true_pose(model):
    gen = torch.Generator().manual_seed(3)
    class_map = _world(gen)
    target = _target(class_map)
    nodes, pts = _nodes(class_map, model, gen)
    fn = lambda poses: score_hypotheses(nodes, pts, CAM_Z, target, poses, chunk_size=1500)[0]

    n_xy, n_yaw, max_xy, max_yaw = 17, 25, 8.0, math.radians(30)
    ex = search_exhaustive(fn, INIT, n_xy, n_yaw, max_xy, max_yaw)
    step_xy, step_yaw = grid_step(n_xy, max_xy), grid_step(n_yaw, max_yaw)
    err = (ex.pose - TRUE)[0]
    assert abs(err[0]) <= step_xy and abs(err[1]) <= step_xy and abs(err[2]) <= step_yaw, err
    assert ex.score_map.shape == (1, n_xy, n_xy, n_yaw)
    assert ex.score.item() == pytest.approx(ex.score_map.max().item())
    # the true pose itself scores about as well as the best grid pose (bilinear blur)
    assert fn(TRUE[:, None])[0, 0] >= ex.score[0] - 0.01

    c2f = search_c2f(fn, INIT, max_xy, max_yaw, coarse_xy=9, coarse_yaw=13, fine_xy=5,
                     fine_yaw=5, levels=2, topk=3)
    d = (c2f.pose - ex.pose)[0]
    assert abs(d[0]) <= step_xy and abs(d[1]) <= step_xy and abs(d[2]) <= step_yaw, d
    assert c2f.scores.shape[1] < ex.scores.shape[1] / 4     # far fewer hypotheses scored
    assert c2f.score[0] >= ex.score[0] - 0.02


def test_oracle_transients_are_downweighted():
    gen = torch.Generator().manual_seed(3)
    class_map = _world(gen)
    target = _target(class_map)
    nodes, pts = _nodes(class_map, "pinhole", gen)
    m, _ = score_hypotheses(nodes, pts, CAM_Z, target, TRUE[:, None])
    # at the truth nearly all weight is on static nodes, which match their class
    assert m.item() > 0.85


def test_coarse_peaks_picks_one_seed_per_basin():
    from cross.models.inference import coarse_peaks

    # two basins on a 9 x 9 x 8 map (full-circle yaw): a broad high one and a narrow lower one
    ix, iy, iyaw = torch.meshgrid(torch.arange(9.0), torch.arange(9.0), torch.arange(8.0),
                                  indexing="ij")
    dyaw = torch.remainder(iyaw - 7 + 4, 8) - 4          # yaw 7 is next to yaw 0
    broad = 5 - 0.1 * ((ix - 2) ** 2 + (iy - 2) ** 2 + dyaw ** 2)
    narrow = 4 - 2.0 * ((ix - 7) ** 2 + (iy - 6) ** 2 + (iyaw - 3) ** 2)
    smap = torch.maximum(broad, narrow)[None]
    top = smap.flatten(1).topk(2).indices[0]
    assert all(int(i) // 72 == 2 for i in top)           # plain top-2: both in the broad basin
    peaks = coarse_peaks(smap, 2, wrap_yaw=True)[0]
    cells = [(int(i) // 72, int(i) // 8 % 9, int(i) % 8) for i in peaks]
    assert cells == [(2, 2, 7), (7, 6, 3)]
    # without the wrap, yaw 0 is a border cell next to nothing: it becomes a maximum of its own
    assert len(coarse_peaks(smap, 3, wrap_yaw=False)[0]) == 3
    # one yaw step (known orientation): a 3 x 3 window in x, y
    flat = coarse_peaks(smap[..., 3:4], 2, wrap_yaw=False)[0]
    assert [(int(i) // 9, int(i) % 9) for i in flat] == [(7, 6), (2, 2)]


def test_c2f_with_peaks_recovers_the_pose_as_exhaustive_does():
    gen = torch.Generator().manual_seed(3)
    class_map = _world(gen)
    target = _target(class_map)
    nodes, pts = _nodes(class_map, "equirect", gen)
    fn = lambda poses: score_hypotheses(nodes, pts, CAM_Z, target, poses, chunk_size=1500)[0]
    max_xy, max_yaw = 8.0, math.pi
    c2f = search_c2f(fn, INIT, max_xy, max_yaw, coarse_xy=9, coarse_yaw=16, fine_xy=5,
                     fine_yaw=5, levels=3, topk=4, peaks=True)
    err = (c2f.pose - TRUE)[0]
    assert err[:2].norm() < 0.5 and abs(err[2]) < math.radians(3), err


def test_c2f_stays_inside_the_search_box():
    """A score that keeps rising past the box's corner (x + y + yaw): the coarse grid's best is
    the corner, and the finer levels around it must not step beyond +-max_xy / +-max_yaw
    (clamp_to_box), where the exhaustive grid never looks; unclamped they do, by up to one step
    of the level before."""
    from cross.models.hypotheses import clamp_to_box
    from simworld.geometry import wrap_rad
    centre = torch.tensor([[10.0, -5.0, 3.0]])          # yaw near +pi: the box wraps
    fn = lambda poses: (poses[..., 0] - centre[:, None, 0] + poses[..., 1]
                        - centre[:, None, 1] + torch.remainder(poses[..., 2] - 3.0 + math.pi,
                                                               2 * math.pi))
    max_xy, max_yaw = 4.0, math.radians(10)
    kw = dict(coarse_xy=5, coarse_yaw=5, fine_xy=5, fine_yaw=5, levels=3, topk=2)
    inside = search_c2f(fn, centre, max_xy, max_yaw, **kw)
    leaky = search_c2f(fn, centre, max_xy, max_yaw, clamp=False, **kw)
    for res, ok in ((inside, True), (leaky, False)):
        d = res.hypotheses - centre[:, None]
        dyaw = wrap_rad(d[..., 2])
        within = (d[..., :2].abs() <= max_xy + 1e-5).all() and (dyaw.abs() <= max_yaw + 1e-5).all()
        assert bool(within) == ok
    d = inside.pose - centre                              # the corner, exactly
    assert torch.allclose(d[0, :2], torch.tensor([max_xy, max_xy]), atol=1e-5)
    assert float(wrap_rad(d[0, 2])) == pytest.approx(max_yaw, abs=1e-5)
    # inside the box a pose is left as it is; over the full circle the yaw is never clipped
    p = torch.tensor([[[11.0, -6.0, 3.05], [20.0, -5.0, -3.0]]])
    q = clamp_to_box(p, centre, max_xy, math.pi)
    assert torch.allclose(q[0, 0], p[0, 0]) and q[0, 1, 0] == pytest.approx(14.0)
    assert q[0, 1, 2] == pytest.approx(-3.0, abs=1e-6)
