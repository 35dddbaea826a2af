"""KITTI satmaps rendered from the dataset's own towns: the stored tile's pixels inside its
square, and no black pixel anywhere HighlyAccurate's rotated, shifted 512 px crop can reach."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from simworld.dataset.reader import read_array, read_dataset_json, read_meta
from simworld.export.kitti import (
    CAMERA_GPS_SHIFT, SATMAP_MPP, SATMAP_RENDER_PX, export_kitti, read_kitti_export,
)
from simworld.export.satmap import SatelliteRenderer
from simworld.geometry import ortho_camera_from_meta


@pytest.fixture(scope="module")
def kitti_out(tiny_pinhole_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("kitti_render") / "KITTI"
    export_kitti(tiny_pinhole_dataset, out)
    return out


def test_render_at_the_stored_camera_is_the_stored_tile(tiny_pinhole_dataset):
    doc = read_dataset_json(tiny_pinhole_dataset)
    r = SatelliteRenderer(tiny_pinhole_dataset, doc)
    try:
        for split, ids in doc["splits"].items():
            for sid in ids:
                m = read_meta(tiny_pinhole_dataset, sid, split)
                got = r.render(m, ortho_camera_from_meta(m["satellite"]))
                assert np.array_equal(got, read_array(tiny_pinhole_dataset, m, "satellite_rgb")), sid
    finally:
        r.close()


def _highly_accurate_crop(sat: Image.Image, heading: float, sx: float, sy: float,
                          theta: float, shift_m: float = 20.0, rot_deg: float = 10.0):
    """HighlyAccurate's SatGrdDataset steps: rotate by the heading, the antenna shift, the
    random shift (here at its extremes), the random rotation, then the 512 px centre crop."""
    rot = sat.rotate(-heading / np.pi * 180)
    al = rot.transform(rot.size, Image.AFFINE, (1, 0, CAMERA_GPS_SHIFT[0] / SATMAP_MPP,
                                                0, 1, CAMERA_GPS_SHIFT[1] / SATMAP_MPP),
                       resample=Image.BILINEAR)
    px = shift_m / SATMAP_MPP
    sh = al.transform(al.size, Image.AFFINE, (1, 0, sx * px, 0, 1, -sy * px),
                      resample=Image.BILINEAR)
    rr = sh.rotate(theta * rot_deg)
    W = rr.size[0]
    lo = (W - 512) // 2
    return np.asarray(rr.crop((lo, lo, lo + 512, lo + 512)))


def test_no_black_pixels_in_the_satmaps_nor_any_loader_crop(kitti_out):
    recs = []
    for f in ("train_files.txt", "test1_files.txt", "test2_files.txt"):
        recs += read_kitti_export(kitti_out, f)
    assert recs
    for r in recs:
        assert r["satmap_size"] == (SATMAP_RENDER_PX, SATMAP_RENDER_PX)
        sat = Image.open(kitti_out / "satmap" / r["file"]).convert("RGB")
        assert not (np.asarray(sat).sum(-1) == 0).any(), r["file"]
        for sx, sy, th in [(1, 1, 1), (-1, 1, -1), (1, -1, 0.5), (-1, -1, -1), (0, 0, 0)]:
            crop = _highly_accurate_crop(sat, r["heading"], sx, sy, th)
            assert not (crop.sum(-1) == 0).any(), (r["file"], sx, sy, th)


def test_tile_satmaps_are_black_beyond_the_stored_tile(tiny_pinhole_dataset, tmp_path):
    """The old behaviour, kept as satmap='tile': what the stored tile does not cover is black,
    and the loader's crop reaches it (the shortcut the rendered satmaps remove)."""
    out = tmp_path / "K"
    export_kitti(tiny_pinhole_dataset, out, satmap="tile")
    r = read_kitti_export(out, "train_files.txt")[0]
    sat = Image.open(out / "satmap" / r["file"]).convert("RGB")
    assert (np.asarray(sat).sum(-1) == 0).mean() > 0.3     # 128 px * 0.4 m tiles: 51 m
    crop = _highly_accurate_crop(sat, r["heading"], 1, 1, 1)
    assert (crop.sum(-1) == 0).any()
