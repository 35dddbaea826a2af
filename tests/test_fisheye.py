"""The fourth ground camera, an equidistant 190-degree fisheye, end to end: generated, verified,
loaded, trained on and evaluated like the pinhole and the panorama (render vs ray casting:
tests/test_render.py and tests/test_dataset_raycast.py)."""

from __future__ import annotations

import json

import numpy as np
import torch

from simworld.dataset.verify import verify
from simworld.geometry import FisheyeCamera

from cross.data.batch import check_batch
from cross.data.loader import CrossViewDataset, collate
from cross.train.config import load_train_config
from cross.train.run_folder import evaluate_run, load_run
from cross.train.trainer import train

from conftest import ROOT


def test_fisheye_dataset_verifies_and_records_the_camera(tiny_fisheye_dataset):
    assert verify(tiny_fisheye_dataset) == []
    doc = json.loads((tiny_fisheye_dataset / "dataset.json").read_text())
    sid = doc["splits"]["train"][0]
    meta = json.loads((tiny_fisheye_dataset / "samples" / sid / "meta.json").read_text())
    g = meta["ground"]
    # SPEC section 1: f (px per radian), cx, cy, fov_deg; the image circle spans the width
    assert g["model"] == "fisheye" and g["fov_deg"] == 190.0 and (g["width"], g["height"]) == (192, 192)
    assert (g["cx"], g["cy"]) == (96.0, 96.0) and g["f"] == 96.0 / np.deg2rad(95.0) and "K" not in g
    cam = FisheyeCamera.from_meta(g)
    depth = np.load(tiny_fisheye_dataset / "samples" / sid / "ground_depth.npy")
    assert (depth[~cam.valid_pixels()] == 0).all() and (depth[cam.valid_pixels()] > 0).mean() > 0.3


def test_fisheye_loads_at_training_resolution(tiny_fisheye_dataset):
    ds = CrossViewDataset(tiny_fisheye_dataset, "train", ground_size=(64, 64), sat_size=64)
    it = ds[0]
    cam = it["ground_camera"]
    assert isinstance(cam, FisheyeCamera) and (cam.width, cam.height) == (64, 64)
    np.testing.assert_allclose(cam.K[0, 0], 192 / 2 / np.deg2rad(95.0) / 3)   # K scaled by 1/3
    outside = ~cam.valid_pixels()
    assert (it["ground_depth"][0][torch.from_numpy(outside)] == 0).all()
    batch = collate([ds[i] for i in range(3)])
    check_batch(batch, need_pose_true=True)
    assert batch.ground_camera.K.shape == (3, 3, 3)


def test_cross_trains_and_evaluates_on_the_fisheye(tiny_fisheye_dataset, tmp_path):
    cfg = load_train_config(ROOT / "scenarios" / "train" / "tiny-fisheye.yaml")
    run = tmp_path / "run"
    train(cfg, tiny_fisheye_dataset, run, progress=False)
    log = [json.loads(l) for l in (run / "train_log.jsonl").read_text().splitlines()]
    first, last = np.mean([r["loss"] for r in log[:5]]), np.mean([r["loss"] for r in log[-5:]])
    assert last < 0.7 * first, (first, last)        # measured: 5.1 -> 2.1
    out = evaluate_run(run, tiny_fisheye_dataset, "test_same", progress=False)
    assert out["n"] == 2 and np.isfinite(out["loc_median_m"])
    # nodes only where the fisheye sees: never outside its image circle
    _, model, _, _ = load_run(run)
    ds = CrossViewDataset(tiny_fisheye_dataset, "test_same", ground_size=(64, 64), sat_size=64)
    batch = collate([ds[0], ds[1]])
    with torch.no_grad():
        nodes = model.prepare(batch).nodes
    assert batch.ground_camera.valid_at(nodes.uv.double()).all()


def test_fisheye_meta_is_checked_by_name(tiny_fisheye_dataset):
    import pytest

    from simworld.dataset.errors import DatasetError
    from simworld.dataset.layout import validate_meta
    doc = json.loads((tiny_fisheye_dataset / "dataset.json").read_text())
    sid = doc["splits"]["train"][0]
    meta = json.loads((tiny_fisheye_dataset / "samples" / sid / "meta.json").read_text())
    validate_meta(meta, "m.json")
    for key, value, words in (("fov_deg", 250.0, "'ground.fov_deg' is 250.0"),
                              ("f", -3.0, "'ground.f' is -3.0"), ("cx", None, "'ground.cx'")):
        bad = dict(meta, ground=dict(meta["ground"], **{key: value}))
        with pytest.raises(DatasetError, match=words):
            validate_meta(bad, "m.json")
