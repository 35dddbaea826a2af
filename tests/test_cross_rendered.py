"""End to end with the renderer: the oracle model localizes on the rendered tiny dataset.

Oracle "network outputs" from the rendered labels, fed through the model's own node selection
(`select_nodes`, NMS + top-N/4 on 4 scales), alignment and matching:

- embeddings: one-hot true classes (ground and satellite), area-pooled to strides 2, 4, 8;
- reliability from the true classes: high for static classes, low for void and vehicles
  (vehicles are transient: the satellite capture parks other cars), plus a rarity bonus
  -log(class frequency) and +log(depth clipped to [1, 25] m) so NMS picks structure that
  constrains the pose (class boundaries far from the camera) instead of 200 pavement pixels
  at the camera's feet; a little noise breaks ties for NMS. Pixels beyond 40 m (mostly
  outside the 51 m tile) get low reliability;
- depth: the rendered range, averaged over valid pixels per scale.

Earlier version of this test (uniform random static pixels, zero reliability, one scale)
failed on 4 of 6 samples: nodes beyond the tile read a zero embedding (cosine 0), so poses
that pull more nodes into the tile win, and the satellite's parked cars were not down-weighted.

Exhaustive search from a noisy pose recovers the true pose within one grid step (0.5 m, 1 deg)
on all but one sample (the remaining one, a nearly uniform parking lot, within two), and
coarse-to-fine returns the exhaustive pose within one exhaustive grid step on every sample.
"""

import math

import torch
import torch.nn.functional as F

from simworld.classes import VEHICLE, VOID

from cross.data.batch import check_batch
from cross.models.alignment import SatelliteTarget, backproject
from cross.models.hypotheses import grid_step
from cross.models.inference import search_c2f, search_exhaustive
from cross.models.matching import score_hypotheses
from cross.models.nodes import select_nodes

STRIDES = (1, 2, 4, 8)
N_XY, N_YAW, MAX_XY, MAX_YAW = 13, 17, 3.0, math.radians(8)        # steps 0.5 m, 1 deg
OFFSET = torch.tensor([[2.0, -1.5, math.radians(5)]])              # init - true, on the grid


def _pool(x, l):
    return x if l == 1 else F.avg_pool2d(x, l)


def _static(cls):
    return (cls != VOID) & (cls != VEHICLE)


def oracle_score_fn(it, gen):
    H, W = it.ground.shape[-2:]
    S = it.sat.shape[-1]
    sem, dep = it.ground_semantic.long(), it.ground_depth
    ok = _static(sem)[:, None] & (dep > 0) & (dep < 40)
    freq = torch.bincount(sem[ok[:, 0]], minlength=8).float() / ok.sum().clamp_min(1)
    rel = torch.where(ok, 3.0, -4.0) - torch.log(freq.clamp_min(1e-3))[sem][:, None] \
        + torch.log(dep.clamp(1, 25)) + 0.5 * torch.rand(dep.shape, generator=gen)
    onehot = F.one_hot(sem, 8).permute(0, 3, 1, 2).float()
    valid = (dep > 0).float()
    nodes = select_nodes([_pool(onehot, l) for l in STRIDES], [_pool(rel, l) for l in STRIDES],
                         [_pool(dep * valid, l) / _pool(valid, l).clamp_min(1e-6) for l in STRIDES],
                         (H, W), 256, wrap=it.ground_camera.wraps)
    pts = backproject(nodes.uv, nodes.depth, it.ground_camera)
    sat = it.sat_semantic.long()
    s_emb = F.one_hot(sat, 8).permute(0, 3, 1, 2).float()
    s_rel = torch.where(_static(sat), 3.0, -4.0)[:, None]
    target = SatelliteTarget([_pool(s_emb, l) for l in STRIDES], [_pool(s_rel, l) for l in STRIDES],
                             it.sat_center, it.sat_mpp, S)
    return lambda p: score_hypotheses(nodes, pts, it.cam_height, target, p, 4096)[0]


def _err(pose, ref):
    d = (pose - ref)[0]
    return d[0].abs().item(), d[1].abs().item(), abs(math.remainder(d[2].item(), 2 * math.pi))


def test_oracle_nodes_from_rendered_samples_localize(tiny_dataset):
    from cross.data.loader import CrossViewDataset, collate
    ds = CrossViewDataset(tiny_dataset, "train")
    sxy, syaw = grid_step(N_XY, MAX_XY), grid_step(N_YAW, MAX_YAW)
    within = lambda e, k: e[0] <= k * sxy + 1e-3 and e[1] <= k * sxy + 1e-3 \
        and e[2] <= k * syaw + 1e-4
    errors, c2f_vs_ex = [], []
    for i in range(len(ds)):
        it = collate([ds[i]])
        check_batch(it)
        fn = oracle_score_fn(it, torch.Generator().manual_seed(i))
        true = it.pose_true
        init = true + OFFSET
        ex = search_exhaustive(fn, init, N_XY, N_YAW, MAX_XY, MAX_YAW)
        c2f = search_c2f(fn, init, MAX_XY, MAX_YAW, coarse_xy=5, coarse_yaw=5, fine_xy=5,
                         fine_yaw=5, levels=2, topk=2)
        assert c2f.scores.shape[1] < ex.scores.shape[1] / 3
        errors.append(_err(ex.pose, true))
        c2f_vs_ex.append(_err(c2f.pose, ex.pose))
    assert sum(within(e, 1) for e in errors) >= len(errors) - 1, errors
    assert all(within(e, 2) for e in errors), errors
    assert all(within(e, 1) for e in c2f_vs_ex), c2f_vs_ex
