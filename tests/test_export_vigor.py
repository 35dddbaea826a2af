"""VIGOR export: layout, names, label offsets (sign and scale), north-centred panoramas."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from PIL import Image

from simworld.dataset import DatasetError
from simworld.dataset.georef import latlon_to_enu
from simworld.dataset.synthetic import make_sample, write_towns
from simworld.dataset.writer import DatasetWriter
from simworld.export.vigor import (
    CITIES, CITY_MPP, CITY_ORIGIN, TILE_PX, export_vigor, read_vigor_export, roll_north_to_center,
)
from simworld.geometry import OrthoCamera, ortho_camera_from_meta

SCEN = {"name": "vigor-test"}
W, H, S = 256, 128, 128


def bearing_pano(yaw_deg: float) -> np.ndarray:
    """Panorama whose red channel peaks at the column facing north (cos of the world bearing)."""
    u = np.arange(W) + 0.5
    world_yaw = np.radians(yaw_deg) - 2 * np.pi * (u / W - 0.5)  # u grows clockwise
    red = 127.5 + 127 * np.cos(world_yaw - np.pi / 2)
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = np.rint(red)[None, :]
    return img


def marked_tile(sample) -> np.ndarray:
    """Black tile with a bright 3x3 block on the camera's pixel."""
    cam = ortho_camera_from_meta(sample.meta["satellite"])
    p = sample.meta["ground"]["pose"]
    u, v = cam.project(np.array([p["x"], p["y"]]))
    tile = np.zeros((S, S, 3), np.uint8)
    tile[int(v) - 1:int(v) + 2, int(u) - 1:int(u) + 2] = 255
    return tile


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    base = tmp_path_factory.mktemp("vigor")
    root, out = base / "ds", base / "out"
    plan = [("town0", "train"), ("town0", "train"), ("town0", "test_same"), ("town1", "train"),
            ("town1", "val"), ("town2", "test_cross"), ("town3", "test_cross")]
    w = DatasetWriter.create(root, SCEN)
    splits: dict[str, list[str]] = {}
    samples = {}
    for i, (town, split) in enumerate(plan):
        s = make_sample(f"p{i:02d}", town, split, model="equirect", width=W, height=H, sat_size=S,
                        mpp=0.2, semi=(i % 2 == 0), seed=i)
        s.ground_rgb = bearing_pano(s.meta["ground"]["pose"]["yaw_deg"])
        s.satellite_rgb = marked_tile(s)
        w.write_sample(s)
        splits.setdefault(split, []).append(s.sample_id)
        samples[s.sample_id] = s
    write_towns(w, samples.values())
    w.finalize(SCEN, splits, "0.1.0")
    info = export_vigor(root, out)
    return root, out, samples, info


def test_layout_names_and_city_assignment(exported):
    _, out, samples, info = exported
    assert {t: v["city"] for t, v in info["towns"].items()} == {
        "town0": "NewYork", "town1": "Seattle", "town2": "SanFrancisco", "town3": "Chicago"}
    for city in CITIES:
        for root, suffix in (("splits", ""), ("splits_new", ""), ("splits__corrected", "__corrected")):
            for name in ("same_area_balanced_train", "same_area_balanced_test", "pano_label_balanced"):
                path = out / root / city / f"{name}{suffix}.txt"
                text = path.read_text()
                assert text == "" or text.endswith("\n")
                for line in text.splitlines():
                    assert len(line.split(" ")) == 13
            assert (out / root / city / "satellite_list.txt").is_file()
    pano = sorted(os.listdir(out / "NewYork" / "panorama"))[0]
    pid, lat, lon, tail = pano.split(",")
    assert pid == "p00" and tail == ".jpg" and abs(float(lat) - CITY_ORIGIN["NewYork"][0]) < 0.01
    tile = sorted(os.listdir(out / "NewYork" / "satellite"))[0]
    assert tile.startswith("satellite_") and tile.endswith(".png")
    with Image.open(out / "NewYork" / "satellite" / tile) as im:
        assert im.size == (TILE_PX, TILE_PX)
    with Image.open(out / "NewYork" / "panorama" / pano) as im:
        assert im.format == "JPEG" and im.size == (W, H)


@pytest.mark.parametrize("label_root", ["splits", "splits_new", "splits__corrected"])
def test_round_trip_positions(exported, label_root):
    _, out, samples, _ = exported
    recs = (read_vigor_export(out, label_root, "samearea", True)
            + read_vigor_export(out, label_root, "samearea", False)
            + read_vigor_export(out, label_root, "crossarea", False))
    got = {r["sample_id"]: r for r in recs}
    want = {sid for sid, s in samples.items() if s.meta["split"] != "val"}
    assert set(got) == want
    for sid, r in got.items():
        s = samples[sid]
        p = s.meta["ground"]["pose"]
        mpp = CITY_MPP[r["city"]]
        np.testing.assert_allclose(r["xy"], (p["x"], p["y"]), atol=1e-3)          # from label offsets
        np.testing.assert_allclose(r["pano_east_north"], r["east_north"], atol=1e-3)  # from the name
        c = s.meta["satellite"]["center"]
        u, v = OrthoCamera(TILE_PX, mpp, tuple(c)).project(np.array([p["x"], p["y"]]))
        assert abs(r["row"] - v) < 1e-3 and abs(r["col"] - u) < 1e-3
        # the exported tile shows the camera's marker at (row, col) within a pixel
        tile = np.asarray(Image.open(r["tiles"][0]))[..., 0].astype(float)
        rows, cols = np.nonzero(tile > 127)
        assert abs(rows.mean() + 0.5 - r["row"]) < 1.0 and abs(cols.mean() + 0.5 - r["col"]) < 1.0
        # semi-positives: their names plus offsets point at the same place
        for k in (1, 2, 3):
            name = os.path.basename(r["tiles"][k])
            tlat, tlon = (float(x) for x in name[len("satellite_"):-4].split("_"))
            te, tn = latlon_to_enu(tlat, tlon, CITY_ORIGIN[r["city"]])
            dr, dc = r["offsets"][k]
            np.testing.assert_allclose((te - dc * mpp, tn - dr * mpp), r["east_north"], atol=1e-3)
    cross = read_vigor_export(out, "splits_new", "crossarea", False)
    assert {r["city"] for r in cross} == {"SanFrancisco", "Chicago"}
    cross_train = read_vigor_export(out, "splits_new", "crossarea", True)
    assert {r["sample_id"] for r in cross_train} == {
        sid for sid, s in samples.items() if s.meta["split"] in ("train", "test_same")}


def test_panorama_centre_faces_north(exported):
    _, out, samples, info = exported
    for sid, entry in info["samples"].items():
        img = np.asarray(Image.open(out / entry["panorama"]))[..., 0].astype(float).mean(axis=0)
        u = np.arange(W) + 0.5
        ang = math.atan2((img * np.sin(2 * np.pi * u / W)).sum(), (img * np.cos(2 * np.pi * u / W)).sum())
        peak_u = (ang / (2 * np.pi) * W) % W
        assert abs(peak_u - W / 2) < 0.5, (sid, peak_u)


def test_roll_is_exact_for_integer_shifts():
    img = np.random.default_rng(0).integers(0, 256, (4, 360, 3), dtype=np.uint8)
    assert np.array_equal(roll_north_to_center(img, 90.0), img)       # already facing north
    assert np.array_equal(roll_north_to_center(img, 0.0), np.roll(img, 90, axis=1))  # east: roll right


def test_refuses_pinhole_datasets(tmp_path):
    root = tmp_path / "ds"
    w = DatasetWriter.create(root, SCEN)
    w.write_sample(make_sample("k0", model="pinhole"))
    write_towns(w, [{"town_id": "town0"}])
    w.finalize(SCEN, {"train": ["k0"]}, "0.1.0")
    with pytest.raises(DatasetError, match="equirect"):
        export_vigor(root, tmp_path / "out")


def test_workers_write_the_same_bytes(exported, tmp_path):
    """Two writer processes give the export of one, file for file."""
    root, out, _, info = exported
    out2 = tmp_path / "out2"
    assert export_vigor(root, out2, workers=2) == info
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(out2) for p in out2.rglob("*") if p.is_file())
    assert all((out / f).read_bytes() == (out2 / f).read_bytes() for f in files)


def test_cli_refuses_workers_for_kitti(tmp_path, capsys):
    from simworld.cli import main
    assert main(["export", "kitti", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--workers", "2"]) == 2
    assert "VIGOR export only" in capsys.readouterr().err
