"""Stored depth, height and classes of rendered datasets against independent Embree ray
casting of the exported towns/TOWN_ID/scene.usdc (SPEC section 3: pixels labelled vehicle in
either view are skipped, since a ground capture may place vehicles differently)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from simworld.classes import VEHICLE
from simworld.geometry import ground_camera_from_meta, ortho_camera_from_meta
from simworld.raycast import RayCaster
from simworld.usd import read_usd_triangles

N_PIXELS = 4000


def _samples(root):
    doc = json.loads((root / "dataset.json").read_text())
    for sid in sum(doc["splits"].values(), []):
        d = root / "samples" / sid
        yield d, json.loads((d / "meta.json").read_text())


def _agreement(root):
    casters = {}
    stats = {"ground": [0, 0, 0], "satellite": [0, 0, 0]}   # checked, depth ok, class ok
    rng = np.random.default_rng(0)
    for d, m in _samples(root):
        tid = m["town_id"]
        if tid not in casters:
            casters[tid] = RayCaster(*read_usd_triangles(root / "towns" / tid / "scene.usdc"))
        rc = casters[tid]
        cam = ground_camera_from_meta(m["ground"])
        sat = ortho_camera_from_meta(m["satellite"])
        for view in ("ground", "satellite"):
            W, H = (cam.width, cam.height) if view == "ground" else (sat.size, sat.size)
            ij = np.stack([rng.integers(0, W, N_PIXELS), rng.integers(0, H, N_PIXELS)], 1)
            uv = ij + 0.5
            if view == "ground":
                depth = np.load(d / "ground_depth.npy")
                sem = np.asarray(Image.open(d / "ground_semantic.png"))
                ref, rcls, _ = rc.ground(cam, np.array(m["ground"]["T_world_cam"]), uv)
                ref = np.where(cam.valid_at(uv), ref, 0.0)   # outside a fisheye's circle: void
                rcls = np.where(cam.valid_at(uv), rcls, 0)
            else:
                depth = np.load(d / "satellite_height.npy")
                sem = np.asarray(Image.open(d / "satellite_semantic.png"))
                ref, rcls, _ = rc.ortho(sat, uv)
            got, gcls = depth[ij[:, 1], ij[:, 0]], sem[ij[:, 1], ij[:, 0]]
            keep = (gcls != VEHICLE) & (rcls != VEHICLE)
            tol = np.maximum(0.01 * np.abs(ref), 0.02)
            s = stats[view]
            s[0] += int(keep.sum())
            s[1] += int((np.abs(got - ref) <= tol)[keep].sum())
            s[2] += int((gcls == rcls)[keep].sum())
    return {v: (s[1] / s[0], s[2] / s[0]) for v, s in stats.items()}


@pytest.fixture(scope="module")
def panorama_512(tmp_path_factory, tiny_scenario_path):
    """tiny.yaml at VIGOR's training resolution (512x256 panoramas from 128 px cube faces):
    tiny's own 256x128 panoramas come from 64 px faces, where silhouettes are a larger share."""
    import yaml

    from simworld.generate import generate
    d = yaml.safe_load(tiny_scenario_path.read_text())
    d["ground"].update(width=512, height=256)
    path = tmp_path_factory.mktemp("pano512") / "tiny512.yaml"
    path.write_text(yaml.safe_dump(d))
    out = path.parent / "ds"
    generate(path, out, limit=6, progress=False)
    return out


def test_equirect_dataset_matches_usd_raycast(panorama_512):
    a = _agreement(panorama_512)
    assert a["ground"][0] >= 0.98 and a["ground"][1] >= 0.98, a      # equirect (cube faces)
    assert a["satellite"][0] >= 0.99 and a["satellite"][1] >= 0.99, a


def test_pinhole_dataset_matches_usd_raycast(tiny_pinhole_dataset):
    a = _agreement(tiny_pinhole_dataset)
    assert a["ground"][0] >= 0.99 and a["ground"][1] >= 0.99, a
    assert a["satellite"][0] >= 0.99 and a["satellite"][1] >= 0.99, a


def test_fisheye_dataset_matches_usd_raycast(tiny_fisheye_dataset):
    a = _agreement(tiny_fisheye_dataset)
    assert a["ground"][0] >= 0.98 and a["ground"][1] >= 0.98, a      # fisheye (cube faces)
    assert a["satellite"][0] >= 0.99 and a["satellite"][1] >= 0.99, a


def test_kitti_export_of_rendered_pinhole_dataset(tiny_pinhole_dataset, tmp_path):
    from simworld.export.kitti import export_kitti, read_kitti_export
    out = tmp_path / "KITTI"
    export_kitti(tiny_pinhole_dataset, out)
    metas = {m["sample_id"]: m for _, m in _samples(tiny_pinhole_dataset)}
    recs = []
    for split_file in ("train_files.txt", "test1_files.txt", "test2_files.txt"):
        recs += read_kitti_export(out, split_file)
    assert {r["sample_id"] for r in recs} >= {s for s, m in metas.items() if m["split"] != "val"}
    for r in recs:
        m = metas[r["sample_id"]]
        assert r["image_size"] == (1242, 375) and r["satmap_size"][0] >= 512
        p = m["ground"]["pose"]
        assert np.hypot(r["xy"][0] - p["x"], r["xy"][1] - p["y"]) < 0.05
        assert abs((np.degrees(r["heading"]) - p["yaw_deg"] + 180) % 360 - 180) < 0.01
        # P_rect_02 in KITTI's integer-centre convention = SPEC K rescaled to 1242x375, minus 0.5
        K = np.array(m["ground"]["K"])
        sx, sy = 1242 / m["ground"]["width"], 375 / m["ground"]["height"]
        np.testing.assert_allclose(r["K_spec"][0, 2], K[0, 2] * sx, atol=1e-3)
        np.testing.assert_allclose(r["K_spec"][1, 2], K[1, 2] * sy, atol=1e-3)
        np.testing.assert_allclose(r["K_kitti"][0, 0], K[0, 0] * sx, rtol=1e-4)
