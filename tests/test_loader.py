"""The torch Dataset: shapes, exact intrinsics scaling, nearest label resize, cache, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from simworld.dataset import DatasetError
from simworld.dataset.synthetic import make_sample, write_towns
from simworld.dataset.writer import DatasetWriter
from simworld.geometry import EquirectCamera, world_to_ground_cam

from cross.data.batch import BATCH_KEYS
from cross.data.derive import MonoPriorConfig, NoiseSetting
from cross.data.loader import CrossViewDataset, collate
from cross.data.resize import nearest_index, resize_nearest, resize_rgb

SCEN = {"name": "loader-test"}


def _dataset(root, model="pinhole", n=6, **kw):
    w = DatasetWriter.create(root, SCEN)
    ids = []
    for i in range(n):
        s = make_sample(f"{model[0]}{i:02d}", model=model, width=kw.get("width", 128),
                        height=kw.get("height", 64), sat_size=kw.get("sat_size", 64), seed=i)
        w.write_sample(s)
        ids.append(s.sample_id)
    write_towns(w, [{"town_id": "town0"}])
    w.finalize(SCEN, {"train": ids}, "0.1.0")
    return ids


@pytest.fixture(scope="module")
def pinhole_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("pin") / "ds"
    _dataset(root, "pinhole", width=160, height=96, sat_size=96)
    return root


def test_items_shapes_dtypes_and_batch_format(pinhole_root):
    ds = CrossViewDataset(pinhole_root, "train", ground_size=(80, 48), sat_size=48,
                          noise=NoiseSetting(translation_m=10, orientation_deg=45),
                          mono_prior=MonoPriorConfig(), experiment_seed=3)
    it = ds[0]
    assert it["ground_camera"].K.shape == (3, 3) and (it["ground_camera"].width,
                                                      it["ground_camera"].height) == (80, 48)
    expect = {"ground": ((3, 48, 80), torch.float32),
              "cam_height": ((), torch.float32), "ground_depth": ((1, 48, 80), torch.float32),
              "ground_semantic": ((48, 80), torch.uint8), "ground_instance": ((48, 80), torch.int32),
              "sat": ((3, 48, 48), torch.float32), "sat_height": ((1, 48, 48), torch.float32),
              "sat_semantic": ((48, 48), torch.uint8), "sat_center": ((2,), torch.float32),
              "sat_mpp": ((), torch.float32), "pose_true": ((3,), torch.float32),
              "pose_init": ((3,), torch.float32), "mono_prior": ((1, 48, 80), torch.float32)}
    for k, (shape, dtype) in expect.items():
        assert tuple(it[k].shape) == shape and it[k].dtype == dtype, k
    assert 0.0 <= float(it["ground"].min()) and float(it["ground"].max()) <= 1.0
    meta = ds.metas[0]
    assert float(it["sat_mpp"]) == pytest.approx(meta["satellite"]["mpp"] * 2)  # 96 -> 48 px
    assert float(it["pose_true"][2]) == pytest.approx(np.deg2rad(meta["ground"]["pose"]["yaw_deg"]), abs=1e-6)
    assert (it["pose_init"] - it["pose_true"])[:2].abs().max() <= 10.0 + 1e-4
    batch = collate([ds[i] for i in range(3)])
    assert batch.ground.shape == (3, 3, 48, 80) and batch.ground_camera.model == "pinhole"
    assert batch.ground_camera.K.shape == (3, 3, 3) and batch.ground_camera.K.dtype == torch.float32
    assert batch.sample_id == ds.ids[:3]
    try:
        from cross.data.batch import check_batch
    except ImportError:
        return
    check_batch(batch, need_pose_true=True)


def test_intrinsics_scale_exactly(pinhole_root):
    """A world point lands at the same relative image position before and after resizing."""
    full = CrossViewDataset(pinhole_root, "train")
    small = CrossViewDataset(pinhole_root, "train", ground_size=(40, 24))
    meta = full.metas[1]
    x, y, z = meta["ground"]["pose"]["x"], meta["ground"]["pose"]["y"], meta["ground"]["pose"]["z"]
    yaw = np.deg2rad(meta["ground"]["pose"]["yaw_deg"])
    pts_w = np.array([[x + 8 * np.cos(yaw) + 1.0, y + 8 * np.sin(yaw) - 2.0, 0.3],
                      [x + 20 * np.cos(yaw), y + 20 * np.sin(yaw), 4.0]])
    cam = world_to_ground_cam(pts_w, np.array(x), np.array(y), np.array(z), np.array(yaw))
    rel = []
    for ds, (W, H) in ((full, (160, 96)), (small, (40, 24))):
        K = np.asarray(ds[1]["ground_camera"].K, float)
        uv = (cam @ K.T)[:, :2] / (cam @ K.T)[:, 2:]
        assert np.all((uv > 0) & (uv < [W, H]))  # the points are in view
        rel.append(uv / [W, H])
    np.testing.assert_allclose(rel[1], rel[0], atol=1e-6)
    # and the image content moves with K: a 4x4 block shrinks onto one pixel at u/4, v/4
    img = np.zeros((96, 160, 3), np.uint8)
    img[40:44, 100:104] = 255
    small_img = resize_rgb(img, 40, 24)
    v, u = np.argwhere(small_img[..., 0] == 255)[0]
    assert (u + 0.5, v + 0.5) == ((100 + 2) / 4, (40 + 2) / 4)


def test_nearest_resize_keeps_only_existing_labels():
    rng = np.random.default_rng(0)
    lab = rng.choice(np.array([0, 3, 4, 6], np.uint8), size=(37, 53))
    depth = rng.choice(np.array([0.0, 2.5, 7.0], np.float32), size=(37, 53))
    for W, H in ((16, 8), (40, 24), (128, 96), (53, 37)):
        out = resize_nearest(lab, W, H)
        assert out.shape == (H, W) and set(np.unique(out)) <= {0, 3, 4, 6}
        assert set(np.unique(resize_nearest(depth, W, H))) <= {0.0, 2.5, 7.0}
    # the picked source pixel contains the target pixel's centre
    idx = nearest_index(10, 4)
    assert list(idx) == [1, 3, 6, 8]


def test_equirect_stays_2to1_and_refuses_other_ratios(tmp_path):
    root = tmp_path / "eq"
    _dataset(root, "equirect", n=2, width=128, height=64)
    ds = CrossViewDataset(root, "train", ground_size=(64, 32))
    it = ds[0]
    assert it["ground"].shape == (3, 32, 64) and it["ground_camera"] == EquirectCamera(64, 32)
    with pytest.raises(DatasetError, match="2:1"):
        CrossViewDataset(root, "train", ground_size=(64, 64))
    with pytest.raises(DatasetError, match="multiples of 8"):
        CrossViewDataset(root, "train", ground_size=(60, 30))
    with pytest.raises(DatasetError, match="no split 'test'"):
        CrossViewDataset(root, "test")


def test_cache_matches_folder_and_works_with_workers(pinhole_root, tmp_path):
    kw = dict(ground_size=(80, 48), sat_size=48, mono_prior=MonoPriorConfig(), experiment_seed=1,
              noise=NoiseSetting(translation_m=5, orientation_deg=10))
    a = CrossViewDataset(pinhole_root, "train", **kw)
    cache = tmp_path / "c" / "train.h5"
    b = CrossViewDataset(pinhole_root, "train", cache=cache, **kw)
    assert cache.is_file() and not [p for p in cache.parent.iterdir() if p.name != "train.h5"]
    for i in range(len(a)):
        ia, ib = a[i], b[i]
        for k, v in ia.items():
            if torch.is_tensor(v):
                assert torch.equal(v, ib[k]), k
            else:
                assert v == ib[k]
    mtime = cache.stat().st_mtime_ns
    CrossViewDataset(pinhole_root, "train", cache=cache, **kw)  # reused, not rebuilt
    assert cache.stat().st_mtime_ns == mtime
    CrossViewDataset(pinhole_root, "train", cache=cache, ground_size=(40, 24), sat_size=48)
    assert cache.stat().st_mtime_ns != mtime  # other sizes: rebuilt
    c = CrossViewDataset(pinhole_root, "train", cache=tmp_path / "p.h5", cache_workers=2, **kw)
    for i in range(len(a)):  # built by two processes: the same arrays
        assert torch.equal(c[i]["ground"], a[i]["ground"]) and torch.equal(c[i]["ground_depth"], a[i]["ground_depth"])
    only = CrossViewDataset(pinhole_root, "train", cache=cache, keys=BATCH_KEYS, **kw)[0]
    assert set(only) == set(BATCH_KEYS) | {"sample_id"}
    b = CrossViewDataset(pinhole_root, "train", cache=cache, **kw)
    b[0]  # the parent opens its handle before the workers fork: they must open their own
    dl = DataLoader(b, batch_size=2, num_workers=2, collate_fn=collate)
    batches = list(dl)
    assert sum(len(x.sample_id) for x in batches) == len(b)
    assert torch.equal(batches[0].ground[0], a[0]["ground"])


def test_damaged_file_gives_one_error_naming_it(tmp_path):
    root = tmp_path / "ds"
    ids = _dataset(root, "pinhole", n=3)
    bad = root / "samples" / ids[1] / "ground_semantic.png"
    data = bytearray(bad.read_bytes())
    data[40] ^= 0xFF
    bad.write_bytes(bytes(data))
    ds = CrossViewDataset(root, "train")
    ds[0]
    with pytest.raises(DatasetError, match="ground_semantic.png"):
        ds[1]
    dl = DataLoader(ds, batch_size=1, num_workers=1, collate_fn=collate)
    with pytest.raises(DatasetError, match=str(bad)):
        list(dl)
    (root / "samples" / ids[2] / "meta.json").unlink()  # missing meta: at construction
    with pytest.raises(DatasetError, match="meta.json: file is missing"):
        CrossViewDataset(root, "train")
    (root / "dataset.json").unlink()
    with pytest.raises(DatasetError, match="dataset.json"):
        CrossViewDataset(root, "train")
