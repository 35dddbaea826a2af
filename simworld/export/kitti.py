"""`simworld export kitti`: a SPEC dataset of pinhole samples in HighlyAccurate's KITTI layout.

    OUT/raw_data/<date>/calib_cam_to_cam.txt                 P_rect_02 (and 00, 01, 03)
    OUT/raw_data/<date>/<drive>/image_02/data/<frame>.png    1242 x 375 RGB
    OUT/raw_data/<date>/<drive>/oxts/data/<frame>.txt        30 fields; 0 lat, 1 lon, 5 yaw
    OUT/satmap/<date>/<drive>/<frame>.png                    1280 x 1280, north-up, 0.195829 m/px
    OUT/{train_files, test1_files, test2_files, val_files}.txt
    OUT/simworld_export.json                                 line -> sample id, town offsets

Names keep KITTI's widths, which the loader slices at fixed positions: date `YYYY_MM_DD` (10
characters, `[:10]`), drive `<date>_drive_NNNN_sync` (26; with the date folder and the slashes
`[:38]` ends after the drive folder), frame `NNNNNNNNNN.png`. One date per distinct camera
(intrinsics after resizing), counting days from 2011_09_26; one drive per (town, sequence id),
a town's samples without a sequence forming one drive; frame = sequence index (else the rank of
the sample id in its drive).

Image: the stored image is resampled to exactly 1242 x 375 (half-pixel-centre resize), K scaled
with `scale_intrinsics`, and written as P_rect_02 in KITTI's integer-centre convention
(cx_kitti = cx_spec - 0.5, cy likewise); HighlyAccurate reads fx, cx, fy, cy from its fields
0, 2, 5, 6.

GPS: as HighlyAccurate's utils.py (`CameraGPS_shift_left = [1.08, 0.26]`, used in
`get_camera_gps_shift_left` and in the loader's affine shift of the satmap), the camera sits
1.08 m ahead of and 0.26 m right of the GPS antenna. So oxts lat/lon is the *antenna* position
camera - 1.08 forward - 0.26 right (forward (cos yaw, sin yaw), right (sin yaw, -cos yaw)), oxts
yaw is the camera yaw (radians, 0 = east, CCW), alt is the camera's world z, and the satmap is
centred on the antenna, so the loader's own shift brings the camera to its centre. The satmap is
north-up at 0.195829 m/px = 156543.03392 cos(49.015 deg) / 2^18 / 2 and, by default
(`satmap='render'`), rendered from the dataset's own towns (`simworld.export.satmap`: the
stored tile's pixels inside its square, the towns continued by a terrain skirt beyond their
edge) at 1280 px: HighlyAccurate rotates the satmap by the heading, shifts it by up to +-20 m
(+ the 1.1 m antenna shift) and crops 512 px, which reaches at most 256 sqrt 2 + 20 sqrt 2 /
0.195829 + 5.7 = 512.1 px from the centre, so no crop ever leaves the rendered area and no
pixel is black. `satmap='tile'` resamples the stored tile to 512 px instead (what lies beyond
it is black; for datasets whose scenario cannot be re-rendered).

Splits: train_files.txt = train, test1_files.txt = test_same, test2_files.txt = test_cross (each
test line followed by fixed shifts ` sx sy theta` in [-1, 1] drawn from the sample id),
val_files.txt = val (train format, an extra). Every file ends with a newline (the loader trims
the last character of each line).

Geography: fake lat/lon on a tangent plane at (49.015, 8.43), town k shifted k * 10 km east.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from simworld.dataset.errors import DatasetError
from simworld.dataset.georef import (
    TOWN_SPACING_M, enu_to_latlon, latlon_to_enu, resample_ortho, resize_to,
)
from simworld.dataset.io import atomic_write_bytes, atomic_write_json, encode_png, read_json
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_array, read_dataset_json, read_meta
from simworld.dataset.streams import sample_rng
from simworld.export.satmap import SatelliteRenderer
from simworld.geometry import (
    OrthoCamera, PinholeCamera, ground_camera_from_meta, ortho_camera_from_meta, scale_intrinsics,
    wrap_rad,
)

IMAGE_W, IMAGE_H = 1242, 375
SATMAP_PX = 512          # satmap='tile': the stored tile resampled (black beyond it)
SATMAP_RENDER_PX = 1280  # satmap='render': > 2 x 512.1 px, the farthest the loader's crop reaches
SATMAP_MPP = 156543.03392 * math.cos(math.radians(49.015)) / 2 ** 18 / 2  # 0.195829 m/px
CAMERA_GPS_SHIFT = (1.08, 0.26)  # forward, right (HighlyAccurate CameraGPS_shift_left)
CAMERA_DISTANCE = 0.54           # stereo baseline, for P_rect_03
ORIGIN = (49.015, 8.43)
FIRST_DATE = _dt.date(2011, 9, 26)
SPLIT_FILES = {"train": "train_files.txt", "test_same": "test1_files.txt",
               "test_cross": "test2_files.txt", "val": "val_files.txt"}
TEST_SPLITS = ("test_same", "test_cross")
EXPORT_JSON = "simworld_export.json"


def _write(path, data: bytes) -> None:
    # Atomic, but without fsyncs: an export is regenerable, and fsyncs dominate its run time.
    atomic_write_bytes(path, data, durable=False)
SHIFT_SEED = 0
OXTS_FIELDS = ("lat lon alt roll pitch yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu "
               "pos_accuracy vel_accuracy navstat numsats posmode velmode orimode").split()


def gps_from_camera(x: float, y: float, yaw: float) -> tuple[float, float]:
    f, r = CAMERA_GPS_SHIFT
    return (x - f * math.cos(yaw) - r * math.sin(yaw), y - f * math.sin(yaw) + r * math.cos(yaw))


def camera_from_gps(gx: float, gy: float, heading: float) -> tuple[float, float]:
    """HighlyAccurate `get_camera_gps_shift_left` (east, north) added to the antenna position."""
    f, r = CAMERA_GPS_SHIFT
    return (gx + f * math.cos(heading) + r * math.sin(heading),
            gy + f * math.sin(heading) - r * math.cos(heading))


def _e(values) -> str:
    return " ".join(f"{float(v):.6e}" for v in np.ravel(values))


def calib_text(K_spec: np.ndarray) -> str:
    """calib_cam_to_cam.txt for a 1242 x 375 camera with SPEC intrinsics K_spec."""
    K = np.array(K_spec, float)
    K[0, 2] -= 0.5  # KITTI / OpenCV integer pixel centres
    K[1, 2] -= 0.5
    lines = ["calib_time: 01-Jan-2012 00:00:00", "corner_dist: 9.950000e-02"]
    for cam in range(4):
        tx = -K[0, 0] * CAMERA_DISTANCE if cam == 3 else 0.0
        P = np.hstack([K, [[tx], [0.0], [0.0]]])
        lines += [f"S_{cam:02d}: {_e([IMAGE_W, IMAGE_H])}", f"K_{cam:02d}: {_e(K)}",
                  f"D_{cam:02d}: {_e(np.zeros(5))}", f"R_{cam:02d}: {_e(np.eye(3))}",
                  f"T_{cam:02d}: {_e([0.0, 0.0, 0.0])}", f"S_rect_{cam:02d}: {_e([IMAGE_W, IMAGE_H])}",
                  f"R_rect_{cam:02d}: {_e(np.eye(3))}", f"P_rect_{cam:02d}: {_e(P)}"]
    return "\n".join(lines) + "\n"


def oxts_line(lat: float, lon: float, alt: float, yaw: float) -> str:
    vals = [f"{lat:.15g}", f"{lon:.15g}", f"{alt:.15g}", "0", "0", f"{yaw:.15g}"]
    vals += ["0"] * 17 + ["0.05", "0.02", "4", "10", "5", "5", "6"]
    assert len(vals) == len(OXTS_FIELDS)
    return " ".join(vals) + "\n"


def export_kitti(dataset_root: str | Path, out_dir: str | Path, satmap: str = "render",
                 progress: bool = False) -> dict:
    """Write the HighlyAccurate KITTI layout of the dataset's pinhole samples into out_dir;
    `satmap`: 'render' (default, no black pixels) or 'tile' (see the module docstring).
    Returns the simworld_export.json content."""
    if satmap not in ("render", "tile"):
        raise DatasetError(f"satmap must be 'render' or 'tile', got {satmap!r}.")
    root, out = Path(dataset_root), Path(out_dir)
    doc = read_dataset_json(root)
    metas = [read_meta(root, sid, split) for split in SPLIT_FILES for sid in doc["splits"].get(split, [])]
    for m in metas:
        if not isinstance(ground_camera_from_meta(m["ground"]), PinholeCamera):
            raise DatasetError(f"{root}/samples/{m['sample_id']}/meta.json: KITTI export needs "
                               f"pinhole samples, this one is {m['ground']['model']!r}.")
    towns = sorted({m["town_id"] for m in metas})
    town_offset = {t: k * TOWN_SPACING_M for k, t in enumerate(towns)}

    def k_export(m):
        K = scale_intrinsics(np.asarray(m["ground"]["K"], float), IMAGE_W / m["ground"]["width"],
                             IMAGE_H / m["ground"]["height"])
        return K, tuple(np.round(K, 9).ravel())

    dates: dict[tuple, str] = {}
    for m in sorted(metas, key=lambda m: m["sample_id"]):
        key = k_export(m)[1]
        if key not in dates:
            dates[key] = (FIRST_DATE + _dt.timedelta(days=len(dates))).strftime("%Y_%m_%d")
    drive_key = lambda m: (m["town_id"], (m.get("sequence") or {}).get("id", ""))  # noqa: E731
    drives: dict[tuple, tuple[str, str]] = {}
    per_date: dict[str, int] = {}
    frames: dict[str, int] = {}
    used: dict[tuple, set] = {}
    for m in sorted(metas, key=lambda m: (drive_key(m), m["sample_id"])):
        date = dates[k_export(m)[1]]
        dk = drive_key(m) + (date,)
        if dk not in drives:
            per_date[date] = per_date.get(date, 0) + 1
            drives[dk] = (date, f"{date}_drive_{per_date[date]:04d}_sync")
        seq = m.get("sequence")
        frame = int(seq["index"]) if seq else len(used.get(dk, ()))
        if frame in used.setdefault(dk, set()):
            raise DatasetError(f"{root}/samples/{m['sample_id']}/meta.json: frame {frame} of drive "
                               f"{drives[dk][1]} is used by two samples.")
        used[dk].add(frame)
        frames[m["sample_id"]] = frame

    renderer = None
    if satmap == "render":
        renderer = SatelliteRenderer(root, doc)
    written_calib = set()
    lines: dict[str, list[str]] = {s: [] for s in SPLIT_FILES}
    samples = {}
    for m in tqdm(metas, desc="export kitti", unit="sample", disable=not progress,
                  dynamic_ncols=True):
        sid = m["sample_id"]
        K, key = k_export(m)
        date, drive = drives[drive_key(m) + (dates[key],)]
        rel = f"{date}/{drive}/{frames[sid]:010d}.png"
        assert len(date) == 10 and len(f"{date}/{drive}/") == 38
        if date not in written_calib:
            _write(out / "raw_data" / date / "calib_cam_to_cam.txt", calib_text(K).encode())
            written_calib.add(date)
        drive_dir = out / "raw_data" / date / drive
        img = resize_to(read_array(root, m, "ground_rgb"), IMAGE_W, IMAGE_H)
        _write(drive_dir / "image_02" / "data" / f"{frames[sid]:010d}.png", encode_png(img))
        x, y, z, yaw = pose_of(m)
        yaw = float(wrap_rad(yaw))
        gx, gy = gps_from_camera(x, y, yaw)
        lat, lon = enu_to_latlon(gx + town_offset[m["town_id"]], gy, ORIGIN)
        _write(drive_dir / "oxts" / "data" / f"{frames[sid]:010d}.txt",
                           oxts_line(float(lat), float(lon), z, yaw).encode())
        if not (drive_dir / "oxts" / "dataformat.txt").exists():
            _write(drive_dir / "oxts" / "dataformat.txt",
                               "".join(f"{f}\n" for f in OXTS_FIELDS).encode())
        if renderer is not None:
            sat_img = renderer.render(m, OrthoCamera(SATMAP_RENDER_PX, SATMAP_MPP, (gx, gy)))
        else:
            sat_img = resample_ortho(read_array(root, m, "satellite_rgb"),
                                     ortho_camera_from_meta(m["satellite"]),
                                     OrthoCamera(SATMAP_PX, SATMAP_MPP, (gx, gy)))
        _write(out / "satmap" / date / drive / f"{frames[sid]:010d}.png", encode_png(sat_img))
        line = rel
        if m["split"] in TEST_SPLITS:
            sx, sy, th = sample_rng(SHIFT_SEED, sid, "export").uniform(-1.0, 1.0, size=3)
            line = f"{rel} {sx:.4f} {sy:.4f} {th:.4f}"
        lines[m["split"]].append(line)
        samples[rel] = {"sample_id": sid, "town_id": m["town_id"], "split": m["split"]}
    for split, name in SPLIT_FILES.items():
        _write(out / name, "".join(f"{l}\n" for l in lines[split]).encode())
    if renderer is not None:
        renderer.close()
    info = {"format": "kitti", "dataset_fingerprint": doc.get("fingerprint"), "origin_latlon": ORIGIN,
            "satmap_mpp": SATMAP_MPP, "satmap": satmap,
            "satmap_px": SATMAP_RENDER_PX if satmap == "render" else SATMAP_PX,
            "camera_gps_shift_forward_right_m": CAMERA_GPS_SHIFT,
            "towns": {t: {"east_offset_m": town_offset[t]} for t in towns}, "files": samples}
    atomic_write_json(out / EXPORT_JSON, info, durable=False)
    return info


# ---------------------------------------------------------------------------------------------
# reading it back the way HighlyAccurate's KITTI_dataset.py does


def read_kitti_export(root: str | Path, split_file: str = "train_files.txt") -> list[dict]:
    """Parse one split file like SatGrdDataset / SatGrdDatasetTest and return per line: file,
    shifts (tests), K at 1242 x 375 in KITTI and SPEC conventions, heading, antenna lat/lon,
    camera east/north (antenna + HighlyAccurate's shift), image and satmap sizes; plus the
    sample id and `xy` in the town frame when simworld_export.json is there."""

    root = Path(root)
    with open(root / split_file, "r") as f:
        file_name = f.readlines()
    info_path = root / EXPORT_JSON
    info = read_json(info_path) if info_path.is_file() else None
    out = []
    for line in [file[:-1] for file in file_name]:
        parts = line.split(" ")
        file_name_ = parts[0]
        shifts = tuple(float(v) for v in parts[1:4]) if len(parts) == 4 else None
        day_dir, drive_dir, image_no = file_name_[:10], file_name_[:38], file_name_[38:]
        K_kitti = None
        with open(os.path.join(root, "raw_data", day_dir, "calib_cam_to_cam.txt"), "r") as f:
            for cl in f.readlines():
                if "P_rect_02" in cl:
                    valus = cl.split(":")[1].strip().split(" ")
                    K_kitti = np.array([[float(valus[0]), 0, float(valus[2])],
                                        [0, float(valus[5]), float(valus[6])], [0, 0, 1]])
                    break
        oxts = os.path.join(root, "raw_data", drive_dir, "oxts/data", image_no.lower().replace(".png", ".txt"))
        with open(oxts, "r") as f:
            content = f.readline().split(" ")
        lat, lon, heading = float(content[0]), float(content[1]), float(content[5])
        with Image.open(os.path.join(root, "raw_data", drive_dir, "image_02/data", image_no.lower())) as im:
            image_size = im.size
        with Image.open(os.path.join(root, "satmap", file_name_)) as im:
            satmap_size = im.size
        ge, gn = latlon_to_enu(lat, lon, ORIGIN)
        ce, cn = camera_from_gps(float(ge), float(gn), heading)
        K_spec = K_kitti.copy()
        K_spec[0, 2] += 0.5
        K_spec[1, 2] += 0.5
        rec = {"file": file_name_, "day_dir": day_dir, "drive_dir": drive_dir, "image_no": image_no,
               "shifts": shifts, "K_kitti": K_kitti, "K_spec": K_spec, "heading": heading,
               "latlon": (lat, lon), "n_oxts_fields": len(content), "gps_east_north": (float(ge), float(gn)),
               "camera_east_north": (ce, cn), "image_size": image_size, "satmap_size": satmap_size}
        if info is not None and file_name_ in info["files"]:
            entry = info["files"][file_name_]
            rec["sample_id"] = entry["sample_id"]
            off = info["towns"][entry["town_id"]]["east_offset_m"]
            rec["xy"] = (ce - off, cn)
            rec["gps_xy"] = (float(ge) - off, float(gn))
        out.append(rec)
    return out
