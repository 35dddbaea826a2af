"""SPEC section 3 layout: file names, paths, the `SampleData` bundle and meta.json.

    DATASET/dataset.json
    DATASET/towns/TOWN_ID/{scene.usdc, town.json}
    DATASET/samples/SAMPLE_ID/{meta.json, ground.png, ground_depth.npy, ground_semantic.png,
                               ground_instance.png, satellite.png, satellite_height.npy,
                               satellite_semantic.png, satellite_instance.png,
                               [satellite_semi1.png .. satellite_semi3.png]}

meta.json is written last by the writer and lists the sha256 of every other file of its sample
under the key `files`, so "meta.json exists and its hashes match" is what "complete" means.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from simworld.dataset.errors import DatasetError
from simworld.geometry import (
    GROUND_CAMERAS, GroundCamera, OrthoCamera, ground_T_world_cam, wrap_deg,
)
from simworld.geometry.poses import yaw_to_R_world_cam

FORMAT_VERSION = 1
DATASET_JSON = "dataset.json"
META_JSON = "meta.json"
SAMPLES_DIR = "samples"
TOWNS_DIR = "towns"
TOWN_FILES = ("scene.usdc", "town.json")
SPLITS = ("train", "val", "test_same", "test_cross")

# Ids become folder names and, in the VIGOR export, parts of comma-separated file names.
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")


@dataclass(frozen=True)
class FileSpec:
    name: str       # file name inside samples/SAMPLE_ID/
    kind: str       # 'rgb' (H, W, 3) uint8 PNG | 'u8' PNG | 'u16' PNG | 'f32' .npy
    view: str       # 'ground' or 'satellite': which meta block gives the expected size


# SampleData field -> file. Order is write order; meta.json comes after all of them.
SAMPLE_FILES: dict[str, FileSpec] = {
    "ground_rgb": FileSpec("ground.png", "rgb", "ground"),
    "ground_depth": FileSpec("ground_depth.npy", "f32", "ground"),
    "ground_semantic": FileSpec("ground_semantic.png", "u8", "ground"),
    "ground_instance": FileSpec("ground_instance.png", "u16", "ground"),
    "satellite_rgb": FileSpec("satellite.png", "rgb", "satellite"),
    "satellite_height": FileSpec("satellite_height.npy", "f32", "satellite"),
    "satellite_semantic": FileSpec("satellite_semantic.png", "u8", "satellite"),
    "satellite_instance": FileSpec("satellite_instance.png", "u16", "satellite"),
    "satellite_semi1": FileSpec("satellite_semi1.png", "rgb", "satellite"),
    "satellite_semi2": FileSpec("satellite_semi2.png", "rgb", "satellite"),
    "satellite_semi3": FileSpec("satellite_semi3.png", "rgb", "satellite"),
}
REQUIRED_FIELDS = tuple(k for k in SAMPLE_FILES if not k.startswith("satellite_semi"))
SEMI_FIELDS = ("satellite_semi1", "satellite_semi2", "satellite_semi3")
FILE_FIELDS = {spec.name: key for key, spec in SAMPLE_FILES.items()}  # file name -> field
_KIND_DTYPE = {"rgb": np.uint8, "u8": np.uint8, "u16": np.uint16, "f32": np.float32}

# ---------------------------------------------------------------------------------------------
# paths


def check_id(value: Any, what: str) -> str:
    if not isinstance(value, str) or not ID_PATTERN.match(value):
        raise DatasetError(f"{what} {value!r} is not a valid id (letters, digits, '_', '.', '-', "
                           f"starting with a letter or digit, at most 128 characters).")
    return value


def sample_relpath(sample_id: str, name: str = "") -> str:
    """'samples/SAMPLE_ID[/name]' with '/' separators (the form dataset.json uses)."""
    return f"{SAMPLES_DIR}/{sample_id}" + (f"/{name}" if name else "")


def town_relpath(town_id: str, name: str = "") -> str:
    return f"{TOWNS_DIR}/{town_id}" + (f"/{name}" if name else "")


def sample_dir(root: str | Path, sample_id: str) -> Path:
    return Path(root) / SAMPLES_DIR / sample_id


def sample_path(root: str | Path, sample_id: str, name: str) -> Path:
    return Path(root) / SAMPLES_DIR / sample_id / name


def town_dir(root: str | Path, town_id: str) -> Path:
    return Path(root) / TOWNS_DIR / town_id


# ---------------------------------------------------------------------------------------------
# meta.json


def build_meta(sample_id: str, town_id: str, split: str,
               ground: GroundCamera, x: float, y: float, z: float,
               yaw_deg: float, satellite: OrthoCamera, *,
               sequence: tuple[str, int] | None = None,
               transients: list[dict] | None = None,
               semi_centers: list[tuple[float, float]] | None = None,
               extra: dict | None = None) -> dict:
    """meta.json content with SPEC's exact keys; T_world_cam from `ground_T_world_cam`.

    x, y, z metres (camera centre), yaw_deg degrees CCW from east (wrapped to (-180, 180]);
    sequence: (id, index) for samples on a driving trajectory; semi_centers: three tile
    centres (vigor-like).

    transients: [{"instance": int, "class": int, "T_world_obj": (4, 4)}]; extra: more top-level
    keys (e.g. {"export": {"vigor_city": "Seattle"}}), refused if they clash with SPEC keys.
    """
    yaw_deg = float(wrap_deg(float(yaw_deg)))  # SPEC range (-180, 180]
    g = ground.to_meta()
    g["T_world_cam"] = ground_T_world_cam(float(x), float(y), float(z), math.radians(yaw_deg)).tolist()
    g["pose"] = {"x": float(x), "y": float(y), "yaw_deg": yaw_deg, "z": float(z)}
    sat = satellite.to_meta()
    if semi_centers is not None:
        sat["semi_centers"] = [[float(c[0]), float(c[1])] for c in semi_centers]
    meta: dict[str, Any] = {"sample_id": sample_id, "town_id": town_id, "split": split,
                            "ground": g, "satellite": sat}
    if sequence is not None:
        meta["sequence"] = {"id": str(sequence[0]), "index": int(sequence[1])}
    if transients is not None:
        meta["transients"] = [{"instance": int(t["instance"]), "class": int(t["class"]),
                               "T_world_obj": np.asarray(t["T_world_obj"], float).tolist()}
                              for t in transients]
    for k, v in (extra or {}).items():
        if k in meta or k == "files":
            raise DatasetError(f"build_meta: extra key {k!r} clashes with a SPEC meta.json key.")
        meta[k] = v
    validate_meta(meta)
    return meta


def _fail(source: str, msg: str):
    raise DatasetError(f"{source}: {msg}.")


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _matrix(v: Any, n: int, m: int) -> np.ndarray | None:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n, m) and np.isfinite(a).all() else None


def validate_meta(meta: Any, source: str = "meta.json") -> dict:
    """Check a meta.json dict against SPEC section 3; DatasetError with one sentence if not."""
    if not isinstance(meta, dict):
        _fail(source, "expected a JSON object")
    for key in ("sample_id", "town_id", "split", "ground", "satellite"):
        if key not in meta:
            _fail(source, f"missing key '{key}'")
    check_id(meta["sample_id"], f"{source}: sample_id")
    check_id(meta["town_id"], f"{source}: town_id")
    if meta["split"] not in SPLITS:
        _fail(source, f"'split' is {meta['split']!r}, expected one of {SPLITS}")

    g = meta["ground"]
    if not isinstance(g, dict):
        _fail(source, "'ground' must be an object")
    for key in ("model", "width", "height", "T_world_cam", "pose"):
        if key not in g:
            _fail(source, f"missing key 'ground.{key}'")
    if g["model"] not in GROUND_CAMERAS:
        _fail(source, f"'ground.model' is {g['model']!r}, expected one of "
                      f"{', '.join(repr(m) for m in GROUND_CAMERAS)}")
    w, h = g["width"], g["height"]
    if not (_int(w) and _int(h) and w > 0 and h > 0 and w % 8 == 0 and h % 8 == 0):
        _fail(source, f"ground size {w}x{h} must be positive integers, multiples of 8")
    problem = GROUND_CAMERAS[g["model"]].meta_problem(g, "ground")
    if problem:
        _fail(source, problem)
    pose = g["pose"]
    if not isinstance(pose, dict) or any(not _num(pose.get(k)) for k in ("x", "y", "yaw_deg", "z")):
        _fail(source, "'ground.pose' needs finite numbers x, y, yaw_deg, z")
    if not -180.0 < pose["yaw_deg"] <= 180.0:
        _fail(source, f"'ground.pose.yaw_deg' is {pose['yaw_deg']}, expected (-180, 180]")
    T = _matrix(g["T_world_cam"], 4, 4)
    if T is None:
        _fail(source, "'ground.T_world_cam' must be a finite 4x4 matrix")
    R = yaw_to_R_world_cam(np.float64(math.radians(pose["yaw_deg"])))
    if (not np.allclose(T[:3, :3], R, atol=1e-6)
            or not np.allclose(T[:3, 3], [pose["x"], pose["y"], pose["z"]], atol=1e-6)
            or not np.allclose(T[3], [0, 0, 0, 1])):
        _fail(source, "'ground.T_world_cam' disagrees with 'ground.pose' (level camera at x, y, z "
                      "with yaw_deg, SPEC section 1)")

    s = meta["satellite"]
    if not isinstance(s, dict):
        _fail(source, "'satellite' must be an object")
    if s.get("model") != "ortho":
        _fail(source, f"'satellite.model' is {s.get('model')!r}, expected 'ortho'")
    if not (_int(s.get("size")) and s["size"] > 0 and s["size"] % 8 == 0):
        _fail(source, f"'satellite.size' is {s.get('size')!r}, expected a positive multiple of 8")
    if not (_num(s.get("mpp")) and s["mpp"] > 0):
        _fail(source, f"'satellite.mpp' is {s.get('mpp')!r}, expected a number > 0")
    c = s.get("center")
    if not (isinstance(c, list) and len(c) == 2 and all(_num(v) for v in c)):
        _fail(source, "'satellite.center' must be [x, y] in metres")
    semi = s.get("semi_centers")
    if semi is not None and not (isinstance(semi, list) and len(semi) == 3 and all(
            isinstance(p, list) and len(p) == 2 and all(_num(v) for v in p) for p in semi)):
        _fail(source, "'satellite.semi_centers' must be three [x, y] pairs")

    seq = meta.get("sequence")
    if seq is not None and not (isinstance(seq, dict) and isinstance(seq.get("id"), str)
                                and _int(seq.get("index")) and seq["index"] >= 0):
        _fail(source, "'sequence' must be {\"id\": str, \"index\": int >= 0}")
    tr = meta.get("transients")
    if tr is not None:
        if not isinstance(tr, list):
            _fail(source, "'transients' must be a list")
        for i, t in enumerate(tr):
            if not (isinstance(t, dict) and _int(t.get("instance")) and _int(t.get("class"))
                    and _matrix(t.get("T_world_obj"), 4, 4) is not None):
                _fail(source, f"'transients[{i}]' needs int instance, int class, 4x4 T_world_obj")
    files = meta.get("files")
    if files is not None and not (isinstance(files, dict) and all(
            isinstance(k, str) and isinstance(v, str) and len(v) == 64 for k, v in files.items())):
        _fail(source, "'files' must map file names to sha256 hex digests")
    return meta


def pose_of(meta: dict) -> tuple[float, float, float, float]:
    """(x, y, z, yaw radians) of a meta.json: the order of `SamplePlan.pose` and
    `simworld.Pose` (x, y, z, yaw_deg)."""
    p = meta["ground"]["pose"]
    return float(p["x"]), float(p["y"]), float(p["z"]), math.radians(float(p["yaw_deg"]))


# ---------------------------------------------------------------------------------------------
# sample bundle


@dataclass
class SampleData:
    """One sample: its meta.json dict and arrays (shapes from meta; H, W ground; S satellite).

    ground_rgb (H, W, 3) uint8; ground_depth (H, W) float32 metres (z-depth pinhole, range
    equirect; 0 = nothing hit); ground_semantic (H, W) uint8; ground_instance (H, W) uint16;
    satellite_rgb (S, S, 3) uint8; satellite_height (S, S) float32 world z; satellite_semantic
    (S, S) uint8; satellite_instance (S, S) uint16; satellite_semi1..3 (S, S, 3) uint8 or None
    (all three or none; vigor-like samples, centres in meta satellite.semi_centers).
    """
    meta: dict
    ground_rgb: np.ndarray
    ground_depth: np.ndarray
    ground_semantic: np.ndarray
    ground_instance: np.ndarray
    satellite_rgb: np.ndarray
    satellite_height: np.ndarray
    satellite_semantic: np.ndarray
    satellite_instance: np.ndarray
    satellite_semi1: np.ndarray | None = None
    satellite_semi2: np.ndarray | None = None
    satellite_semi3: np.ndarray | None = None

    @property
    def sample_id(self) -> str:
        return self.meta["sample_id"]

    def arrays(self) -> dict[str, tuple[FileSpec, np.ndarray]]:
        """{field: (FileSpec, array)} for the files this sample has, in write order."""
        return {k: (SAMPLE_FILES[k], getattr(self, k)) for k in SAMPLE_FILES
                if getattr(self, k) is not None}

    def validate(self) -> "SampleData":
        """Check meta and every array's shape and dtype; DatasetError naming the field."""
        sid = self.meta.get("sample_id") if isinstance(self.meta, dict) else None
        src = f"sample {sid!r}"
        validate_meta(self.meta, f"{src} meta")
        g, s = self.meta["ground"], self.meta["satellite"]
        sizes = {"ground": (g["height"], g["width"]), "satellite": (s["size"], s["size"])}
        semis = [getattr(self, k) is not None for k in SEMI_FIELDS]
        if any(semis) and not all(semis):
            _fail(src, "needs all three satellite_semi images or none")
        if all(semis) != ("semi_centers" in s):
            _fail(src, "satellite_semi1..3 and meta satellite.semi_centers must come together")
        for f in fields(self):
            if f.name == "meta" or getattr(self, f.name) is None:
                continue
            spec, a = SAMPLE_FILES[f.name], np.asarray(getattr(self, f.name))
            want = sizes[spec.view] + ((3,) if spec.kind == "rgb" else ())
            if a.shape != want:
                _fail(src, f"{f.name} has shape {a.shape}, expected {want} from meta.json")
            dtype = _KIND_DTYPE[spec.kind]
            if spec.kind == "f32":
                if a.dtype.kind != "f":
                    _fail(src, f"{f.name} must be floating point, got {a.dtype}")
                if not np.isfinite(a).all():
                    _fail(src, f"{f.name} has non-finite values")
                if f.name == "ground_depth" and (a < 0).any():
                    _fail(src, "ground_depth has negative values")
            elif a.dtype != dtype:  # no silent casts of colours or ids
                _fail(src, f"{f.name} must be {np.dtype(dtype)}, got {a.dtype}")
        return self
