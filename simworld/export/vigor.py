"""`simworld export vigor`: a SPEC dataset of panoramas in the public VIGOR layout.

    OUT/<City>/panorama/<sample id>,<lat>,<lon>,.jpg        the ground panorama, north-centred
    OUT/<City>/satellite/satellite_<lat>_<lon>.png           640 x 640 tiles at the city's mpp
    OUT/splits/<City>/{satellite_list.txt, same_area_balanced_train.txt,
                       same_area_balanced_test.txt, pano_label_balanced.txt}
    OUT/splits_new/<City>/...                                the same files (CCVPE's label_root)
    OUT/splits__corrected/<City>/{satellite_list.txt, same_area_balanced_train__corrected.txt,
                           same_area_balanced_test__corrected.txt, pano_label_balanced__corrected.txt}
    OUT/simworld_export.json                                 town offsets, sample -> files map

Cities: a town's city is meta.json `export.vigor_city`, else dataset.json
`export.vigor_city[TOWN]`, else derived: towns with test_cross samples go to SanFrancisco and
Chicago (alternating over sorted town ids), the others to NewYork and Seattle.

Label files: same_area_balanced_train = train samples, same_area_balanced_test = test_same,
pano_label_balanced = every sample of the city but val (as in VIGOR: cross-area training reads
it for NewYork/Seattle, cross-area testing for SanFrancisco/Chicago); val samples go to the extra file
same_area_balanced_val.txt (VIGOR has no validation split; loaders ignore the file). Files a city
has nothing for are written empty, since loaders open them for all four cities.

A label line is `pano pos dr dc semi1 dr dc semi2 dr dc semi3 dr dc` with offsets in pixels at
640 px such that the camera is at tile row 320 + dr, column 320 - dc (continuous SPEC pixel
coordinates), the convention CCVPE's heatmap and CROSS's process_data.py read.

Tiles: each stored tile is resampled (bilinear) onto a 640 px tile with the same centre at the
mpp the loaders hard-code for the city, so their metric conversions hold; parts beyond the
stored tile are black. Samples without semi-positive tiles repeat the positive tile (with its
offset) as their three semi-positives.

Orientation: as in the released data, the panorama's centre column faces north. The stored
panorama's centre faces the camera yaw psi (CCW from east) and u grows clockwise, so it is rolled
right by (90 - psi) / 360 * W pixels (linear interpolation for the fractional part, wrapping).
East is then at 3/4 of the width. The true yaw is not in the export (VIGOR has none); loaders
draw their own rotation.

Geography: fake lat/lon from a local tangent plane at a fixed origin per city
(`simworld.dataset.georef`), town k of a city shifted k * 10 km east.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from simworld.dataset.errors import DatasetError
from simworld.dataset.georef import (
    TOWN_SPACING_M, encode_jpeg, enu_to_latlon, latlon_to_enu, resample_ortho,
)
from simworld.dataset.io import atomic_write_bytes, atomic_write_json, encode_png, read_json
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_array, read_dataset_json, read_meta
from simworld.geometry import (
    EquirectCamera, OrthoCamera, ground_camera_from_meta, ortho_camera_from_meta,
)
from simworld.scenario import CITIES, CITY_MPP, CROSS_AREA_CITIES, SAME_AREA_CITIES

CITY_ORIGIN = {"NewYork": (40.7128, -74.0060), "Seattle": (47.6062, -122.3321),
               "SanFrancisco": (37.7749, -122.4194), "Chicago": (41.8781, -87.6298)}
TILE_PX = 640
LABEL_FILES = ("same_area_balanced_train", "same_area_balanced_test", "pano_label_balanced")
# The released `splits`, CCVPE's `splits_new`, SliceMatch's corrected labels (G2SWeakly, FG2...).
LABEL_ROOTS = (("splits", ""), ("splits_new", ""), ("splits__corrected", "__corrected"))
EXPORT_JSON = "simworld_export.json"


def _write(path, data: bytes) -> None:
    # Atomic, but without fsyncs: an export is regenerable, and fsyncs dominate its run time.
    atomic_write_bytes(path, data, durable=False)


def _fmt(v: float) -> str:
    return f"{v:.10f}"


def tile_name(lat: float, lon: float) -> str:
    return f"satellite_{_fmt(lat)}_{_fmt(lon)}.png"


def pano_name(sample_id: str, lat: float, lon: float) -> str:
    return f"{sample_id},{_fmt(lat)},{_fmt(lon)},.jpg"


def roll_north_to_center(pano: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Roll an equirect panorama (H, W, 3) whose centre faces yaw_deg so its centre faces north."""
    W = pano.shape[1]
    shift = ((90.0 - yaw_deg) / 360.0 * W) % W
    k = int(math.floor(shift))
    f = shift - k
    a = np.roll(pano, k, axis=1).astype(np.float32)
    if f > 1e-9:
        a = (1.0 - f) * a + f * np.roll(pano, k + 1, axis=1).astype(np.float32)
    return np.clip(np.rint(a), 0, 255).astype(np.uint8)


def assign_cities(metas: list[dict], doc: dict) -> dict[str, str]:
    """{town id: city} (module docstring gives the rule)."""
    explicit: dict[str, str] = {}
    table = (doc.get("export") or {}).get("vigor_city") or {}
    for m in metas:
        city = (m.get("export") or {}).get("vigor_city") or table.get(m["town_id"])
        if city is not None:
            if city not in CITIES:
                raise DatasetError(f"town {m['town_id']!r}: vigor_city {city!r} is not one of {CITIES}.")
            if explicit.setdefault(m["town_id"], city) != city:
                raise DatasetError(f"town {m['town_id']!r} is assigned to two VIGOR cities.")
    towns = sorted({m["town_id"] for m in metas})
    cross = {m["town_id"] for m in metas if m["split"] == "test_cross"}
    out = dict(explicit)
    same_i = cross_i = 0
    for t in towns:
        if t in out:
            continue
        if t in cross:
            out[t] = CROSS_AREA_CITIES[cross_i % 2]
            cross_i += 1
        else:
            out[t] = SAME_AREA_CITIES[same_i % 2]
            same_i += 1
    return out


def _write_sample(job) -> None:
    """One sample's files: the north-centred panorama and the tiles assigned to it."""
    root, m, out, pano_path, writes, jpeg_quality = job
    root, out = Path(root), Path(out)
    img = roll_north_to_center(read_array(root, m, "ground_rgb"), m["ground"]["pose"]["yaw_deg"])
    _write(out / pano_path, encode_jpeg(img, jpeg_quality))
    src = ortho_camera_from_meta(m["satellite"])
    for field, center, mpp, path in writes:
        dst = OrthoCamera(TILE_PX, mpp, center)
        tile = resample_ortho(read_array(root, m, field), OrthoCamera(src.size, src.mpp, center), dst)
        _write(out / path, encode_png(tile))


def _run_jobs(fn, jobs: list, workers: int, progress: bool, desc: str) -> None:
    """fn(job) for every job, in `workers` processes (each file depends on its job alone, so
    the bytes do not depend on the number of workers)."""
    bar = tqdm(total=len(jobs), desc=desc, unit="sample", disable=not progress,
               dynamic_ncols=True)
    try:
        if workers <= 1 or len(jobs) < 2:
            for job in jobs:
                fn(job)
                bar.update(1)
            return
        with ProcessPoolExecutor(workers) as pool:
            for _ in pool.map(fn, jobs, chunksize=8):
                bar.update(1)
    finally:
        bar.close()


def export_vigor(dataset_root: str | Path, out_dir: str | Path, jpeg_quality: int = 95,
                 workers: int = 1, progress: bool = False) -> dict:
    """Write the VIGOR layout of the dataset's panorama samples into out_dir, the images in
    `workers` processes (the bytes do not depend on it). Returns the simworld_export.json
    content."""
    root, out = Path(dataset_root), Path(out_dir)
    doc = read_dataset_json(root)
    order = [(split, sid) for split in ("train", "val", "test_same", "test_cross")
             for sid in doc["splits"].get(split, [])]
    metas = [read_meta(root, sid, split) for split, sid in order]
    for m in metas:
        if not isinstance(ground_camera_from_meta(m["ground"]), EquirectCamera):
            raise DatasetError(f"{root}/samples/{m['sample_id']}/meta.json: VIGOR export needs "
                               f"equirect panoramas, this sample is {m['ground']['model']!r}.")
    city_of = assign_cities(metas, doc)
    town_offset = {}
    for city in CITIES:
        for k, t in enumerate(sorted(t for t, c in city_of.items() if c == city)):
            town_offset[t] = k * TOWN_SPACING_M

    tiles: dict[str, set[str]] = {c: set() for c in CITIES}
    labels: dict[str, dict[str, list[str]]] = {c: {n: [] for n in LABEL_FILES + ("same_area_balanced_val",)}
                                               for c in CITIES}
    samples, jobs = {}, []
    for m in metas:   # names, labels and which sample writes which tile: here, in order
        sid, city = m["sample_id"], city_of[m["town_id"]]
        origin, mpp, dx = CITY_ORIGIN[city], CITY_MPP[city], town_offset[m["town_id"]]
        x, y, _, _ = pose_of(m)
        lat, lon = enu_to_latlon(x + dx, y, origin)
        pano = pano_name(sid, float(lat), float(lon))
        semi_c = m["satellite"].get("semi_centers")
        fields = ["satellite_rgb"] + (["satellite_semi1", "satellite_semi2", "satellite_semi3"]
                                      if semi_c else ["satellite_rgb"] * 3)
        src = ortho_camera_from_meta(m["satellite"])
        centers = [src.center] + ([tuple(c) for c in semi_c] if semi_c else [src.center] * 3)
        parts, writes = [pano], []
        for field, c in zip(fields, centers):
            dst = OrthoCamera(TILE_PX, mpp, (float(c[0]), float(c[1])))
            tlat, tlon = enu_to_latlon(c[0] + dx, c[1], origin)
            name = tile_name(float(tlat), float(tlon))
            if name not in tiles[city]:
                writes.append((field, dst.center, mpp, f"{city}/satellite/{name}"))
                tiles[city].add(name)
            u, v = dst.project(np.array([x, y]))
            parts += [name, f"{v - TILE_PX / 2:.6f}", f"{TILE_PX / 2 - u:.6f}"]
        jobs.append((str(root), m, str(out), f"{city}/panorama/{pano}", writes, jpeg_quality))
        line = " ".join(parts)
        split = m["split"]
        if split == "train":
            labels[city]["same_area_balanced_train"].append(line)
        elif split == "test_same":
            labels[city]["same_area_balanced_test"].append(line)
        elif split == "val":
            labels[city]["same_area_balanced_val"].append(line)
        if split != "val":  # as in VIGOR: every panorama of the city (val held out)
            labels[city]["pano_label_balanced"].append(line)
        samples[sid] = {"city": city, "panorama": f"{city}/panorama/{pano}", "split": split,
                        "town_id": m["town_id"]}
    _run_jobs(_write_sample, jobs, workers, progress, "export vigor")

    for city in CITIES:
        sat_list = "".join(f"{n}\n" for n in sorted(tiles[city]))
        for label_root, suffix in LABEL_ROOTS:
            d = out / label_root / city
            _write(d / "satellite_list.txt", sat_list.encode())
            for name, lines in labels[city].items():
                _write(d / f"{name}{suffix}.txt", "".join(f"{l}\n" for l in lines).encode())
        (out / city / "panorama").mkdir(parents=True, exist_ok=True)
        (out / city / "satellite").mkdir(parents=True, exist_ok=True)
    info = {"format": "vigor", "dataset_fingerprint": doc.get("fingerprint"),
            "tile_px": TILE_PX, "city_mpp": CITY_MPP, "city_origin_latlon": CITY_ORIGIN,
            "towns": {t: {"city": city_of[t], "east_offset_m": town_offset[t]} for t in sorted(city_of)},
            "samples": samples,
            "orientation": "panorama centre column faces north; u grows clockwise (east at 3/4 width)"}
    atomic_write_json(out / EXPORT_JSON, info, durable=False)
    return info


# ---------------------------------------------------------------------------------------------
# reading it back the way the loaders do (CCVPE datasets.py VIGORDataset)


def read_vigor_export(root: str | Path, label_root: str = "splits_new", split: str = "samearea",
                      train: bool = True) -> list[dict]:
    """Parse an exported VIGOR folder like CCVPE does and return one dict per panorama:
    pano path, city (by path substring), panoid, pano lat/lon, tile paths, offsets (dr, dc),
    the positive position (row = 320 + dr, col = 320 - dc), and east/north in the city frame
    from the tile name plus offsets; plus `xy` in the town frame when simworld_export.json is
    there."""
    root = Path(root)
    suffix = dict(LABEL_ROOTS)[label_root]
    if split == "samearea":
        cities = list(CITIES)
        name = "same_area_balanced_train" if train else "same_area_balanced_test"
    elif split == "crossarea":
        cities = list(SAME_AREA_CITIES) if train else list(CROSS_AREA_CITIES)
        name = "pano_label_balanced"
    else:
        raise ValueError(f"split must be 'samearea' or 'crossarea', got {split!r}")
    sat_index: dict[str, int] = {}
    sat_list: list[str] = []
    for city in cities:
        with open(os.path.join(root, label_root, city, "satellite_list.txt")) as f:
            for line in f.readlines():
                sat_list.append(os.path.join(root, city, "satellite", line.replace("\n", "")))
                sat_index[line.replace("\n", "")] = len(sat_list) - 1
    info_path = root / EXPORT_JSON
    info = read_json(info_path) if info_path.is_file() else None
    out = []
    for city_dir in cities:
        with open(os.path.join(root, label_root, city_dir, f"{name}{suffix}.txt")) as f:
            for line in f.readlines():
                data = np.array(line.split(" "))
                label = [sat_index[data[i]] for i in (1, 4, 7, 10)]
                delta = np.array([data[2:4], data[5:7], data[8:10], data[11:13]]).astype(float)
                grd = os.path.join(root, city_dir, "panorama", data[0])
                city = next(c for c in CITIES if c in grd)  # substring detection, as the loaders
                panoid, plat, plon = data[0].split(",")[:3]
                tile = os.path.basename(sat_list[label[0]])
                tlat, tlon = (float(v) for v in tile[len("satellite_"):-len(".png")].split("_"))
                te, tn = latlon_to_enu(tlat, tlon, CITY_ORIGIN[city])
                dr, dc = delta[0]
                mpp = CITY_MPP[city]
                east, north = te - dc * mpp, tn - dr * mpp  # row = 320 + dr, col = 320 - dc
                pe, pn = latlon_to_enu(float(plat), float(plon), CITY_ORIGIN[city])
                rec = {"panorama": grd, "city": city, "panoid": panoid,
                       "pano_latlon": (float(plat), float(plon)),
                       "tiles": [sat_list[i] for i in label], "offsets": delta,
                       "row": TILE_PX / 2 + dr, "col": TILE_PX / 2 - dc, "mpp": mpp,
                       "east_north": (float(east), float(north)),
                       "pano_east_north": (float(pe), float(pn))}
                if info is not None and panoid in info["samples"]:
                    off = info["towns"][info["samples"][panoid]["town_id"]]["east_offset_m"]
                    rec["sample_id"] = panoid
                    rec["xy"] = (float(east) - off, float(north))
                out.append(rec)
    return out
