"""simworld's library API: renders in memory equal the generated dataset's, exact offsets,
the loader's batch schema, bit-identical across processes, and the pytest plugin's fixtures."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest

import simworld
from simworld.classes import VEHICLE
from simworld.config import ConfigError
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_array, read_dataset_json, read_meta
from simworld.geometry import ortho_camera_from_meta

from cross.data.loader import CrossViewDataset, collate
from cross.data.pairs import to_batch

from conftest import ROOT


@pytest.fixture(scope="module")
def town():
    return simworld.load_town("tiny", seed=0)


def _town0_sample(root):
    doc = read_dataset_json(root)
    t0 = next(t for t, v in doc["towns"].items() if v["area"] == "same")
    for sid in doc["splits"]["train"]:
        meta = read_meta(root, sid, "train")
        if meta["town_id"] == t0:
            return meta
    raise AssertionError("no train sample of town 0")


def test_load_town_is_cached_and_is_the_generated_town(town, tiny_dataset):
    assert simworld.load_town("tiny", seed=0) is town
    assert simworld.load_town(ROOT / "scenarios/tiny.yaml", seed=0) is town
    assert town.town_id == _town0_sample(tiny_dataset)["town_id"]


def test_renders_equal_the_datasets(town, tiny_dataset):
    """A dataset sample's pose and tile rendered through the API: the satellite height and
    classes are the dataset's, bit for bit; the ground depth too wherever neither capture
    has a vehicle within 2 px (the dataset's ground capture re-draws its vehicles, and the
    panorama's depth at a vehicle's edge is resampled from cube faces that saw it)."""
    from scipy.ndimage import binary_dilation
    meta = _town0_sample(tiny_dataset)
    p = meta["ground"]["pose"]
    cam = ortho_camera_from_meta(meta["satellite"])
    sat = town.render_satellite(cam.center, cam.size, cam.mpp)
    assert np.array_equal(sat.depth, read_array(tiny_dataset, meta, "satellite_height"))
    assert np.array_equal(sat.semantic, read_array(tiny_dataset, meta, "satellite_semantic"))
    g = town.render_ground(simworld.Pose(p["x"], p["y"], p["z"], p["yaw_deg"]))
    ds_sem = read_array(tiny_dataset, meta, "ground_semantic")
    static = ~binary_dilation((g.semantic == VEHICLE) | (ds_sem == VEHICLE), iterations=2)
    assert static.mean() > 0.9
    assert np.array_equal(g.semantic[static], ds_sem[static])
    assert np.array_equal(g.depth[static], read_array(tiny_dataset, meta, "ground_depth")[static])


def test_pair_offsets_and_pixel_are_exact(town):
    for pose in town.random_poses(5, seed=2):
        assert town.is_free(pose.x, pose.y)
        pair = town.pair(pose, (4.5, -2.25))
        assert pair.offset_m == pytest.approx((4.5, -2.25), abs=1e-9)
        S, mpp = pair.satellite.camera.size, pair.satellite.camera.mpp
        # SPEC ortho model: u = S/2 + (x - ex)/mpp, v = S/2 - (y - ny)/mpp
        assert pair.position_px == pytest.approx([S / 2 + 4.5 / mpp, S / 2 + 2.25 / mpp])
        assert pair.ground.rgb.shape == (pair.ground.camera.height, pair.ground.camera.width, 3)


def test_to_batch_matches_the_loader(town, tiny_dataset):
    """The batch of an API pair at a sample's pose and tile equals the dataset loader's item in
    every key that does not depend on appearance or re-drawn vehicles."""
    meta = _town0_sample(tiny_dataset)
    x, y, z, yaw = pose_of(meta)
    cam = ortho_camera_from_meta(meta["satellite"])
    pose = simworld.Pose(x, y, z, float(np.degrees(yaw)))
    pair = simworld.Pair(town.render_ground(pose), town.render_satellite(cam.center, cam.size,
                                                                         cam.mpp),
                         pose, town.town_id, meta["sample_id"])
    got = to_batch([pair], ground_size=(64, 32), sat_size=64)
    ds = CrossViewDataset(tiny_dataset, "train", ground_size=(64, 32), sat_size=64)
    want = collate([ds[ds.ids.index(meta["sample_id"])]])
    assert got.ground_camera == want.ground_camera
    for k in ("cam_height", "sat_height", "sat_semantic", "sat_center", "sat_mpp",
              "pose_true", "pose_init"):
        g, w = getattr(got, k), getattr(want, k)
        assert g.dtype == w.dtype and g.shape == w.shape, k
        assert np.array_equal(g.numpy(), w.numpy()), k
    for k in ("ground", "sat", "ground_depth", "ground_semantic"):
        assert getattr(got, k).shape == getattr(want, k).shape, k
        assert getattr(got, k).dtype == getattr(want, k).dtype, k


CHILD = r"""
import hashlib, simworld
town = simworld.load_town("tiny", seed=0)
p = town.pair(town.random_poses(3, seed=5)[2], (1.0, 2.0), appearance_seed=4)
h = hashlib.sha256()
for a in (p.ground.rgb, p.ground.depth, p.ground.instance, p.satellite.rgb, p.satellite.depth):
    h.update(a.tobytes())
print(h.hexdigest())
"""


def test_bit_identical_across_processes(town):
    p = town.pair(town.random_poses(3, seed=5)[2], (1.0, 2.0), appearance_seed=4)
    h = hashlib.sha256()
    for a in (p.ground.rgb, p.ground.depth, p.ground.instance, p.satellite.rgb, p.satellite.depth):
        h.update(a.tobytes())
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip().splitlines()[-1]
    assert out == h.hexdigest()


def test_appearance_seed_changes_only_the_colours(town):
    pose = town.random_poses(1, seed=7)[0]
    a, b = town.pair(pose, appearance_seed=0), town.pair(pose, appearance_seed=1)
    assert not np.array_equal(a.ground.rgb, b.ground.rgb)
    assert np.array_equal(a.ground.depth, b.ground.depth)
    assert np.array_equal(a.satellite.semantic, b.satellite.semantic)


def test_unknown_scenario_name_is_one_sentence():
    with pytest.raises(ConfigError, match="no scenario named 'nowhere'; shipped: .*tiny"):
        simworld.load_town("nowhere")


def test_plugin_fixtures(simworld_pairs, simworld_town):
    pairs = simworld_pairs(n=3, max_offset_m=4.0, seed=0)
    assert len(pairs) == 3 and all(p.town_id == simworld_town.town_id for p in pairs)
    assert all(max(map(abs, p.offset_m)) <= 4.0 for p in pairs)
    fixed = simworld_pairs(n=2, offsets=[(1.0, 0.0), (0.0, -3.0)])
    assert [p.offset_m for p in fixed] == [pytest.approx((1.0, 0.0)), pytest.approx((0.0, -3.0))]
