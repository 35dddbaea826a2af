"""End to end with the renderer: oracle nodes from a rendered tiny dataset localize.

Nodes are ground pixels with their rendered depth and class (one-hot), the target is the
rendered satellite class map: if the renderer and the CROSS alignment agree on every
convention (frames, yaw, pixel centres, equirect longitude, ortho tile), exhaustive search
from a noisy pose recovers the true pose.
"""

import math

import torch
import torch.nn.functional as F

from cross.alignment import SatelliteTarget, backproject
from cross.batch import check_batch
from cross.inference import search_exhaustive
from cross.matching import score_hypotheses
from cross.nodes import Nodes
from simworld.geometry import angle_error_deg


def test_oracle_nodes_from_rendered_samples_localize(tiny_dataset):
    from simworld.dataset.loader import CrossViewDataset, collate
    ds = CrossViewDataset(tiny_dataset, "train")
    errors = []
    for i in range(len(ds)):
        it = collate([ds[i]])
        check_batch(it)
        H, W = it["ground"].shape[-2:]
        S = it["sat"].shape[-1]
        sem, dep = it["ground_semantic"].long(), it["ground_depth"][:, 0]
        ok = (sem > 0) & (sem != 6) & (dep > 0) & (dep < 60)       # static, seen, not too far
        idx = ok.flatten(1).nonzero()[:, 1]
        idx = idx[torch.randperm(len(idx), generator=torch.Generator().manual_seed(i))[:256]]
        uv = torch.stack([idx % W + 0.5, idx // W + 0.5], -1).float()[None]
        d, cls = dep.flatten(1)[:, idx], sem.flatten(1)[:, idx]
        nodes = Nodes(uv, F.one_hot(cls, 8).float(), torch.zeros_like(d), d,
                      torch.zeros(len(idx), dtype=torch.long))
        pts = backproject(uv, d, it["ground_model"], it["K"], W, H)
        onehot = F.one_hot(it["sat_semantic"].long(), 8).permute(0, 3, 1, 2).float()
        target = SatelliteTarget([onehot], [torch.zeros(1, 1, S, S)], it["sat_center"],
                                 it["sat_mpp"], S)
        fn = lambda p: score_hypotheses(nodes, pts, it["cam_height"], target, p)[0]
        true = it["pose_true"]
        r = search_exhaustive(fn, true + torch.tensor([[3.0, -2.0, 0.2]]), 21, 41, 5.0,
                              math.radians(20))
        xy = (r.pose - true)[0, :2].norm().item()
        yaw = angle_error_deg(math.degrees(r.pose[0, 2].item()), math.degrees(true[0, 2].item()))
        errors.append((xy, yaw))
    good = [xy <= 1.6 and yaw <= 2.0 for xy, yaw in errors]   # grid steps 0.5 m, 1 deg
    assert sum(good) >= len(good) - 1, errors
