"""Testing localization code with simworld's pytest plugin (run: pytest examples).

Two localizers with known orientation are checked on pairs whose offsets are known exactly:
- a 40-line semantic matcher that lifts the panorama's exact depth and classes to the ground
  plane and slides them over the satellite's classes (the kind of baseline a researcher writes
  first, and the kind of test they write for their own method);
- CROSS's oracle: an untrained CROSS model whose depth, classes and reliability are swapped for
  the exact ones (cross/analysis/oracle.py), searched over the same offsets by its own scorer.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from simworld.classes import BUILDING, ROAD, TREE
from simworld.geometry import ground_cam_to_world, pixel_centers

STATIC = (ROAD, BUILDING, TREE)


def semantic_matcher(pair, max_offset_m: float = 8.0, step_m: float = 0.5):
    """(east, north) offset of the camera from the tile centre, known yaw: the candidate
    that puts the most lifted ground pixels onto satellite pixels of their own class."""
    g, s = pair.ground, pair.satellite
    uv = pixel_centers(g.camera.width, g.camera.height)
    ok = np.isin(g.semantic, STATIC) & (g.depth > 0) & (g.depth < 30)
    pts = g.camera.unproject(uv[ok], g.depth[ok])                     # (N, 3) camera frame
    yaw = math.radians(pair.pose.yaw_deg)
    xy = ground_cam_to_world(pts, np.array(0.0), np.array(0.0), np.array(0.0),
                             np.array(yaw))[..., :2]                  # offsets from the camera
    cls = g.semantic[ok]
    best, best_score = (0.0, 0.0), -1.0
    steps = np.arange(-max_offset_m, max_offset_m + 1e-9, step_m)
    for dx in steps:
        for dy in steps:
            c = np.asarray(s.camera.center)
            uv_s = s.camera.project(xy + c + (dx, dy))
            inside = np.all((uv_s >= 0) & (uv_s < s.camera.size), axis=1)
            col, row = uv_s[inside].astype(int).T
            score = float(np.mean(s.semantic[row, col] == cls[inside])) if inside.any() else 0
            if score > best_score:
                best, best_score = (float(dx), float(dy)), score
    return best


def test_semantic_matcher_recovers_the_offsets(simworld_pairs):
    pairs = simworld_pairs(n=10, max_offset_m=6.0, seed=0)
    errors = [math.hypot(*(np.subtract(semantic_matcher(p), p.offset_m))) for p in pairs]
    assert np.median(errors) < 1.0, errors


def test_pairs_are_deterministic(simworld_pairs):
    a, b = simworld_pairs(n=2, seed=3), simworld_pairs(n=2, seed=3)
    for p, q in zip(a, b):
        assert p.pose == q.pose and p.offset_m == q.offset_m
        assert np.array_equal(p.ground.rgb, q.ground.rgb)
        assert np.array_equal(p.satellite.semantic, q.satellite.semantic)


def test_cross_oracle_localizes(simworld_pairs):
    """CROSS's scorer with exact depth, classes and reliability (128 nodes of an untrained
    model, 128x64 panoramas, 128 px tiles), searched exhaustively over +-8 m in 0.5 m steps at
    the known yaw (pose_init = the tile centre at the true yaw)."""
    torch = pytest.importorskip("torch")
    from cross.analysis.oracle import apply_swaps
    from cross.config import SearchConfig
    from cross.data.pairs import to_batch
    from cross.models.cross_model import CrossModel
    from cross.models.inference import localize
    from cross.train.config import load_train_config

    pairs = simworld_pairs(n=8, max_offset_m=6.0, seed=1)
    cfg = load_train_config(Path(__file__).resolve().parents[1] / "scenarios/train/tiny.yaml")
    torch.manual_seed(0)
    model = CrossModel(cfg.model.model_copy(update={"num_nodes": 128})).eval()
    init = [(p.satellite.camera.center[0], p.satellite.camera.center[1],
             math.radians(p.pose.yaw_deg)) for p in pairs]
    batch = to_batch(pairs, ground_size=(128, 64), sat_size=128, pose_init=init)
    search = SearchConfig(search="exhaustive", n_xy=33, n_yaw=1, max_xy_m=8.0, max_yaw_deg=0.0)
    with torch.no_grad():
        prep = apply_swaps(model.prepare(batch), batch, {"depth", "semantics", "reliability"})
        pose = localize(model, batch, search, prep=prep).pose
    err = torch.linalg.vector_norm(pose[:, :2] - batch.pose_true[:, :2], dim=1)
    assert float(err.median()) < 0.75, err      # measured: 0.22 m
