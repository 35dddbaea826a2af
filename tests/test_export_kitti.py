"""KITTI export in HighlyAccurate's layout: widths, 1242x375, P_rect_02, oxts, satmap geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from simworld.dataset.synthetic import make_sample, write_towns
from simworld.dataset.writer import DatasetWriter
from simworld.export.kitti import (
    CAMERA_GPS_SHIFT, IMAGE_H, IMAGE_W, SATMAP_MPP, SATMAP_PX, export_kitti, read_kitti_export,
)
from simworld.geometry import angle_error_deg, ortho_camera_from_meta, scale_intrinsics

SCEN = {"name": "kitti-test"}
W, H, S = 256, 128, 256
MARK = (100, 40)  # top-left of a 4x4 block in the stored ground image


def marked(sample):
    g = np.zeros((H, W, 3), np.uint8)
    g[MARK[1]:MARK[1] + 4, MARK[0]:MARK[0] + 4] = 255
    sample.ground_rgb = g
    cam = ortho_camera_from_meta(sample.meta["satellite"])
    p = sample.meta["ground"]["pose"]
    u, v = cam.project(np.array([p["x"], p["y"]]))
    t = np.zeros((S, S, 3), np.uint8)
    t[int(v) - 1:int(v) + 2, int(u) - 1:int(u) + 2] = 255  # 3x3 block on the camera (0.2 m px)
    sample.satellite_rgb = t
    return sample


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    base = tmp_path_factory.mktemp("kitti")
    root, out = base / "ds", base / "out"
    plan = [("town0", "train", ("a", 0)), ("town0", "train", ("a", 1)), ("town0", "train", ("a", 2)),
            ("town0", "test_same", ("b", 7)), ("town1", "test_cross", None), ("town1", "val", None)]
    w = DatasetWriter.create(root, SCEN)
    splits, samples = {}, {}
    for i, (town, split, seq) in enumerate(plan):
        s = marked(make_sample(f"k{i:02d}", town, split, model="pinhole", width=W, height=H,
                               sat_size=S, mpp=0.2, sequence=seq, seed=i))
        w.write_sample(s)
        splits.setdefault(split, []).append(s.sample_id)
        samples[s.sample_id] = s
    write_towns(w, samples.values())
    w.finalize(SCEN, splits, "0.1.0")
    export_kitti(root, out, satmap="tile")
    return root, out, samples


def _all(out):
    return {name: read_kitti_export(out, name) for name in
            ("train_files.txt", "test1_files.txt", "test2_files.txt", "val_files.txt")}


def test_split_files_and_fixed_widths(exported):
    _, out, samples = exported
    recs = _all(out)
    assert [len(recs[n]) for n in recs] == [3, 1, 1, 1]
    for name in recs:
        text = (out / name).read_text()
        assert text.endswith("\n")
    for r in recs["test1_files.txt"] + recs["test2_files.txt"]:
        assert r["shifts"] is not None and all(-1 <= v <= 1 for v in r["shifts"])
    for r in recs["train_files.txt"]:
        assert r["shifts"] is None
        date, drive = r["day_dir"], r["drive_dir"]
        assert len(date) == 10 and date[4] == date[7] == "_" and drive.endswith("_sync/")
        assert drive[11:21] == date and r["image_no"].endswith(".png") and len(r["image_no"]) == 14
    assert [r["image_no"] for r in recs["train_files.txt"]] == [
        "0000000000.png", "0000000001.png", "0000000002.png"]
    assert recs["test1_files.txt"][0]["image_no"] == "0000000007.png"


def test_round_trip_pose_and_intrinsics(exported):
    _, out, samples = exported
    for name, recs in _all(out).items():
        for r in recs:
            s = samples[r["sample_id"]]
            p = s.meta["ground"]["pose"]
            np.testing.assert_allclose(r["xy"], (p["x"], p["y"]), atol=1e-4)
            assert angle_error_deg(math.degrees(r["heading"]), p["yaw_deg"]) < 1e-9
            assert r["image_size"] == (IMAGE_W, IMAGE_H) and r["satmap_size"] == (SATMAP_PX, SATMAP_PX)
            assert r["n_oxts_fields"] == 30
            K = scale_intrinsics(np.array(s.meta["ground"]["K"]), IMAGE_W / W, IMAGE_H / H)
            np.testing.assert_allclose(r["K_spec"], K, rtol=1e-6)
            assert r["K_kitti"][0, 2] == pytest.approx(K[0, 2] - 0.5, rel=1e-6)
            assert r["K_kitti"][1, 2] == pytest.approx(K[1, 2] - 0.5, rel=1e-6)
            # the antenna sits 1.08 m behind and 0.26 m left of the camera
            d = np.subtract(r["xy"], r["gps_xy"])
            yaw = r["heading"]
            assert d @ [math.cos(yaw), math.sin(yaw)] == pytest.approx(CAMERA_GPS_SHIFT[0], abs=1e-6)
            assert d @ [math.sin(yaw), -math.cos(yaw)] == pytest.approx(CAMERA_GPS_SHIFT[1], abs=1e-6)


def test_image_resampled_consistently_with_K(exported):
    _, out, _ = exported
    r = _all(out)["train_files.txt"][0]
    img = np.asarray(Image.open(out / "raw_data" / r["drive_dir"] / "image_02/data" / r["image_no"]))
    v, u = np.nonzero(img[..., 0] > 64)
    w = img[v, u, 0].astype(float)
    cu, cv = (u * w).sum() / w.sum() + 0.5, (v * w).sum() / w.sum() + 0.5
    assert abs(cu - (MARK[0] + 2) * IMAGE_W / W) < 0.5 and abs(cv - (MARK[1] + 2) * IMAGE_H / H) < 0.5


def test_satmap_centred_on_gps_and_loader_alignment_puts_camera_at_centre(exported):
    _, out, samples = exported
    for r in _all(out)["train_files.txt"]:
        sat = Image.open(out / "satmap" / r["file"]).convert("RGB")
        a = np.asarray(sat)[..., 0].astype(float)
        rows, cols = np.nonzero(a > 127)
        # north-up at SATMAP_MPP around the antenna: the camera is at its shift from the centre
        e, n = np.subtract(r["xy"], r["gps_xy"])
        assert abs(cols.mean() + 0.5 - (SATMAP_PX / 2 + e / SATMAP_MPP)) < 1.0
        assert abs(rows.mean() + 0.5 - (SATMAP_PX / 2 - n / SATMAP_MPP)) < 1.0
        # HighlyAccurate's own steps (rotate by -heading, shift by CameraGPS_shift_left) bring
        # the camera to the centre of the satmap, heading along +u (east)
        heading = r["heading"]
        rot = sat.rotate(-heading / np.pi * 180)
        al = rot.transform(rot.size, Image.AFFINE, (1, 0, CAMERA_GPS_SHIFT[0] / SATMAP_MPP,
                                                    0, 1, CAMERA_GPS_SHIFT[1] / SATMAP_MPP),
                           resample=Image.BILINEAR)
        b = np.asarray(al)[..., 0].astype(float)
        rr, cc = np.nonzero(b > 0.5 * b.max())
        assert abs(rr.mean() + 0.5 - SATMAP_PX / 2) < 1.5 and abs(cc.mean() + 0.5 - SATMAP_PX / 2) < 1.5


def test_calib_and_oxts_text_format(exported):
    _, out, _ = exported
    r = _all(out)["train_files.txt"][0]
    calib = (out / "raw_data" / r["day_dir"] / "calib_cam_to_cam.txt").read_text().splitlines()
    p = [l for l in calib if l.startswith("P_rect_02:")][0]
    assert len(p.split(":")[1].strip().split(" ")) == 12
    oxts = (out / "raw_data" / r["drive_dir"] / "oxts/data" / r["image_no"].replace(".png", ".txt")).read_text()
    assert oxts.endswith("\n") and "  " not in oxts and len(oxts.split(" ")) == 30


def test_export_is_deterministic(exported, tmp_path):
    root, out, _ = exported
    export_kitti(root, tmp_path / "again", satmap="tile")
    for rel in ("train_files.txt", "test1_files.txt"):
        assert (out / rel).read_bytes() == (tmp_path / "again" / rel).read_bytes()
    r = _all(out)["train_files.txt"][1]
    for sub in (f"satmap/{r['file']}", f"raw_data/{r['drive_dir']}image_02/data/{r['image_no']}"):
        assert (out / sub).read_bytes() == (tmp_path / "again" / sub).read_bytes()
