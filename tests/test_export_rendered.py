"""Exports of a rendered dataset read back the way the public loaders read them."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from simworld.export.kitti import export_kitti, read_kitti_export
from simworld.export.vigor import CITY_MPP, export_vigor, read_vigor_export


def _metas(root):
    doc = json.loads((root / "dataset.json").read_text())
    return {sid: json.loads((root / "samples" / sid / "meta.json").read_text())
            for ids in doc["splits"].values() for sid in ids}


def test_vigor_export_positions_and_cities(tiny_dataset, tmp_path):
    out = tmp_path / "VIGOR"
    export_vigor(tiny_dataset, out)
    metas = _metas(tiny_dataset)
    recs = read_vigor_export(out, "splits__corrected", "samearea", train=True)
    recs += read_vigor_export(out, "splits_new", "samearea", train=False)
    recs += read_vigor_export(out, "splits_new", "crossarea", train=False)
    seen = set()
    for r in recs:
        m = metas[r["sample_id"]]
        p = m["ground"]["pose"]
        # the position recovered from tile name + offsets is the true one within a pixel
        assert np.hypot(r["xy"][0] - p["x"], r["xy"][1] - p["y"]) < CITY_MPP[r["city"]]
        assert r["city"] == m["export"]["vigor_city"]
        assert Image.open(r["tiles"][0]).size == (640, 640)
        assert all(abs(d) < 320 for d in r["offsets"][0])  # positive tile contains the camera
        seen.add(r["sample_id"])
    cross = {sid for sid, m in metas.items() if m["split"] == "test_cross"}
    assert cross <= seen
    assert {metas[s]["export"]["vigor_city"] for s in cross} <= {"SanFrancisco", "Chicago"}


def test_vigor_export_panorama_faces_north(tiny_dataset, tmp_path):
    """The exported panorama's centre column shows what the rendered panorama shows at the
    column that looks north."""
    out = tmp_path / "VIGOR"
    export_vigor(tiny_dataset, out)
    metas = _metas(tiny_dataset)
    r = read_vigor_export(out, "splits_new", "samearea", train=True)[0]
    m = metas[r["sample_id"]]
    src = np.asarray(Image.open(tiny_dataset / "samples" / r["sample_id"] / "ground.png"), float)
    exp = np.asarray(Image.open(r["panorama"]).convert("RGB").resize(src.shape[1::-1]), float)
    W = src.shape[1]
    # in the stored panorama, u = W/2 looks along yaw; north (yaw 90) is (yaw - 90)/360 W to the right
    u_north = int(round((W / 2 + (m["ground"]["pose"]["yaw_deg"] - 90.0) / 360.0 * W))) % W
    col_src = src[:, u_north]
    col_exp = exp[:, W // 2]
    assert np.abs(col_src - col_exp).mean() < np.abs(col_src - exp[:, (W // 2 + W // 4) % W]).mean()
