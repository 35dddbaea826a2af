"""A torch `Dataset` over a SPEC dataset split, at a training resolution, with an HDF5 cache.

`CrossViewDataset(root, split, ground_size=(Wg, Hg), sat_size=S, ...)[i]` is a dict (the
`cross/data/batch.py` format plus extras; `collate` batches it):

==================  =====================  ================================================
key                 shape / dtype          meaning
==================  =====================  ================================================
sample_id           str                    (collate: list of str)
ground_camera       GroundCamera           the camera of the Hg x Wg image (`resized`:
                                           pinhole / fisheye K scaled exactly; collate:
                                           `stack_cameras`, K as a (B, 3, 3) float32 tensor)
ground              (3, Hg, Wg) float32    RGB in [0, 1] (area/linear resize)
cam_height          () float32             world z of the camera centre, metres
ground_depth        (1, Hg, Wg) float32    of the camera's depth_kind (z-depth / range), 0 = none;
                                           nearest resize (never mixes surfaces)
ground_semantic     (Hg, Wg) uint8         class ids, nearest resize (.long() for losses)
ground_instance     (Hg, Wg) int32         instance ids, nearest resize
sat                 (3, S, S) float32      satellite RGB in [0, 1], north up
sat_height          (1, S, S) float32      world z of the top surface, nearest resize
sat_semantic        (S, S) uint8           class ids, nearest resize
sat_center          (2,) float32           world (x, y) of the tile centre, metres
sat_mpp             () float32             metres per pixel of the S x S tile
pose_true           (3,) float32           (x, y, yaw) metres, metres, radians CCW from east
pose_init           (3,) float32           derive.initial_pose for (experiment_seed, noise);
                                           equal to pose_true when noise is None
mono_prior          (1, Hg, Wg) float32    only with mono_prior=MonoPriorConfig(...): simulated
                                           monocular depth of unknown scale, 0 = none
==================  =====================  ================================================

Resizing: ground RGB with OpenCV (INTER_AREA shrinking, INTER_LINEAR enlarging; both use the
half-pixel-centre convention, so K scales exactly with `PinholeCamera.resized`); labels and
depth by picking source pixel floor((i + 0.5) * W / Wg), the pixel containing the target
pixel's centre. The equirect image is simply resized (it must stay 2:1).

Cache: `cache=PATH` stores every split sample at the training resolution in one uncompressed
HDF5 file (built once, written to a temporary name and renamed; rebuilt if the dataset
fingerprint, split or sizes differ). The file is opened lazily in each process (DataLoader
workers included) and never shared across a fork. Noisy poses and the mono prior are derived
per item from the cached ground truth, so one cache serves every experiment seed and noise.

`keys=(...)` returns only those keys (plus sample_id and ground_camera), e.g. `BATCH_KEYS`, the
ones `cross/data/batch.py` reads; `cache_workers=N` builds the cache with N processes.

Errors: a missing or damaged file raises `DatasetError` naming the file; meta.json files
(or the cache) are read when the Dataset is built, so most problems surface before training.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from simworld.dataset.errors import DatasetError
from simworld.dataset.georef import resize_to
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_array, read_dataset_json, read_meta, split_ids
from simworld.geometry import ground_camera_from_meta, ortho_camera_from_meta, stack_cameras

from cross.data.derive import MonoPriorConfig, NoiseSetting, initial_pose
from cross.data.derive import mono_prior as derive_mono_prior

CACHE_VERSION = 1
BATCH_KEYS = ("ground", "ground_camera", "cam_height", "sat", "sat_center", "sat_mpp", "pose_true",
              "pose_init", "mono_prior")
_ARRAYS = ("ground", "ground_depth", "ground_semantic", "ground_instance", "sat", "sat_height",
           "sat_semantic")


# ---------------------------------------------------------------------------------------------
# resizing


def nearest_index(n_src: int, n_dst: int) -> np.ndarray:
    """Source index of each target pixel: the source pixel containing its centre."""
    return np.minimum(((np.arange(n_dst) + 0.5) * (n_src / n_dst)).astype(np.int64), n_src - 1)


def resize_nearest(a: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest resize of a label / depth image (H, W[, C]) without mixing values."""
    if a.shape[0] == height and a.shape[1] == width:
        return a
    return a[nearest_index(a.shape[0], height)[:, None], nearest_index(a.shape[1], width)[None, :]]


resize_rgb = resize_to  # one RGB resize for the loader and the exports (georef.resize_to)


def _check_size(ground_size, sat_size, ground: dict | None) -> None:
    """ground: a meta.json ground block whose camera must resize to ground_size."""
    if ground_size is not None:
        w, h = ground_size
        if w <= 0 or h <= 0 or w % 8 or h % 8:
            raise DatasetError(f"ground_size {w}x{h} must be positive multiples of 8.")
        if ground is not None:
            try:
                ground_camera_from_meta(ground).resized(w, h)
            except ValueError as e:
                raise DatasetError(f"ground_size {w}x{h}: {e}.") from None
    if sat_size is not None and (sat_size <= 0 or sat_size % 8):
        raise DatasetError(f"sat_size {sat_size} must be a positive multiple of 8.")


# ---------------------------------------------------------------------------------------------
# one sample at training resolution (numpy), shared by the folder path and the cache builder


def _chw(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a.transpose(2, 0, 1))


def resize_sample(read, meta: dict, ground_size, sat_size) -> dict[str, np.ndarray]:
    """One sample's arrays at training size from `read(field)` (SAMPLE_FILES names, e.g.
    'ground_rgb'): 'ground' (3, Hg, Wg) and 'sat' (3, S, S) uint8, the labels and depths
    (H, W) as stored."""
    g, s = meta["ground"], meta["satellite"]
    W, H = ground_size or (g["width"], g["height"])
    S = sat_size or s["size"]
    return {  # RGB channels-first, as torch wants them (and as the cache stores them)
        "ground": _chw(resize_rgb(read("ground_rgb"), W, H)),
        "ground_depth": resize_nearest(read("ground_depth"), W, H),
        "ground_semantic": resize_nearest(read("ground_semantic"), W, H),
        "ground_instance": resize_nearest(read("ground_instance"), W, H),
        "sat": _chw(resize_rgb(read("satellite_rgb"), S, S)),
        "sat_height": resize_nearest(read("satellite_height"), S, S),
        "sat_semantic": resize_nearest(read("satellite_semantic"), S, S),
    }


def load_resized(root: Path, meta: dict, ground_size, sat_size,
                 check_hash: bool = False) -> dict[str, np.ndarray]:
    """`resize_sample` of a sample on disk; `check_hash`: each file against meta.json."""
    return resize_sample(lambda field: read_array(root, meta, field, check_hash), meta,
                         ground_size, sat_size)


def cameras_at(meta: dict, ground_size, sat_size):
    """(ground camera, OrthoCamera) of a sample at the training resolution."""
    cam = ground_camera_from_meta(meta["ground"])
    if ground_size is not None:
        cam = cam.resized(*ground_size)
    sat = ortho_camera_from_meta(meta["satellite"])
    if sat_size is not None:
        sat = sat.resized(sat_size)
    return cam, sat


# ---------------------------------------------------------------------------------------------
# cache


def _cache_attrs(doc: dict, split: str, ids: list[str], ground_size, sat_size) -> dict:
    return {"cache_version": CACHE_VERSION, "fingerprint": doc.get("fingerprint", ""),
            "split": split, "ground_size": json.dumps(list(ground_size) if ground_size else None),
            "sat_size": json.dumps(sat_size), "sample_ids": json.dumps(ids)}


def _cache_matches(path: Path, attrs: dict) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return all(f.attrs.get(k) == v for k, v in attrs.items())
    except (OSError, KeyError):
        return False


def _load_for_cache(args) -> dict[str, np.ndarray]:
    return load_resized(*args)


def build_cache(root: str | Path, split: str, path: str | Path, ground_size=None,
                sat_size=None, metas: list[dict] | None = None, workers: int = 0) -> Path:
    """Write the HDF5 cache of `split` at the given resolution (atomically) unless a matching
    one exists; `workers` > 0 decodes and resizes samples in that many processes (the file is
    written by this one, in sample order). Returns its path."""

    root, path = Path(root), Path(path)
    doc = read_dataset_json(root)
    ids = split_ids(doc, split, root)
    attrs = _cache_attrs(doc, split, ids, ground_size, sat_size)
    if path.is_file() and _cache_matches(path, attrs):
        return path
    if metas is None:
        metas = [read_meta(root, sid, split) for sid in ids]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    # the cache is read instead of the files from now on: check each file's hash once, here
    jobs = [(root, m, ground_size, sat_size, True) for m in metas]
    pool = None
    if workers > 0 and len(jobs) > 1:  # started before any HDF5 file is open in this process
        pool = ProcessPoolExecutor(workers)
    try:
        results = pool.map(_load_for_cache, jobs, chunksize=4) if pool else map(_load_for_cache, jobs)
        with h5py.File(tmp, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v
            f.create_dataset("meta", data=[json.dumps(m) for m in metas],
                             dtype=h5py.string_dtype())
            dsets = None
            for i, (meta, arrays) in enumerate(zip(metas, results)):
                dsets = _cache_put(f, dsets, i, len(metas), meta, arrays, root)
        os.replace(tmp, path)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        tmp.unlink(missing_ok=True)
    return path


def _cache_put(f, dsets, i: int, n: int, meta: dict, arrays: dict, root: Path):
    if dsets is None:  # shapes of the first sample; all must agree (same sizes)
        dsets = {k: f.create_dataset(k, shape=(n,) + a.shape, dtype=a.dtype, chunks=(1,) + a.shape)
                 for k, a in arrays.items()}
    for k, a in arrays.items():
        if a.shape != dsets[k].shape[1:]:
            raise DatasetError(f"{root}/samples/{meta['sample_id']}: {k} is {a.shape}, other "
                               f"samples {dsets[k].shape[1:]}; give ground_size and sat_size to "
                               f"cache mixed sizes.")
        dsets[k][i] = a
    return dsets


# ---------------------------------------------------------------------------------------------
# the Dataset


class CrossViewDataset(Dataset):
    """Samples of one split as dicts of tensors (module docstring lists the keys)."""

    def __init__(self, root: str | Path, split: str, *, ground_size: tuple[int, int] | None = None,
                 sat_size: int | None = None, experiment_seed: int = 0,
                 noise: NoiseSetting | None = None, mono_prior: MonoPriorConfig | None = None,
                 cache: str | Path | None = None, cache_workers: int = 0,
                 keys: tuple[str, ...] | None = None):
        self.root = Path(root)
        self.split = split
        self.ground_size = tuple(ground_size) if ground_size is not None else None
        self.sat_size = sat_size
        self.experiment_seed = int(experiment_seed)
        self.noise = noise
        self.mono = mono_prior
        # Only these tensor keys are returned (fewer bytes through DataLoader workers' pipes).
        self.keys = None if keys is None else frozenset(keys) | {"sample_id", "ground_camera"}
        doc = read_dataset_json(self.root)
        self.ids = split_ids(doc, split, self.root)
        self.cache_path = None
        if cache is not None:
            _check_size(self.ground_size, sat_size, None)
            self.cache_path = build_cache(self.root, split, cache, self.ground_size, sat_size,
                                          workers=cache_workers)
            with h5py.File(self.cache_path, "r") as f:
                self.metas = [json.loads(m) for m in f["meta"].asstr()[()]]
        else:
            self.metas = [read_meta(self.root, sid, split) for sid in self.ids]
        for m in self.metas:
            _check_size(self.ground_size, sat_size, m["ground"])
        self._h5 = None
        self._h5_pid = None

    def __len__(self) -> int:
        return len(self.ids)

    def __getstate__(self):  # h5py handles never travel to another process
        state = self.__dict__.copy()
        state["_h5"], state["_h5_pid"] = None, None
        return state

    def _cache_datasets(self) -> dict:
        """This process's open HDF5 datasets (opened on first use after a fork or unpickling)."""
        if self._h5 is None or self._h5_pid != os.getpid():
            try:
                f = h5py.File(self.cache_path, "r")
                self._h5 = {k: f[k] for k in _ARRAYS}
            except (OSError, KeyError) as e:
                raise DatasetError(f"{self.cache_path}: the cache cannot be opened ({e}).") from None
            self._h5_pid = os.getpid()
        return self._h5

    def arrays(self, i: int) -> dict[str, np.ndarray]:
        """The numpy arrays of item i at training resolution (cache or files); RGB as (3, H, W)."""
        if self.cache_path is None:
            return load_resized(self.root, self.metas[i], self.ground_size, self.sat_size)
        dsets = self._cache_datasets()
        try:
            return {k: d[i] for k, d in dsets.items()}
        except (OSError, KeyError) as e:
            raise DatasetError(f"{self.cache_path}: item {i} cannot be read ({e}).") from None

    def __getitem__(self, i: int) -> dict:
        meta = self.metas[i]
        a = self.arrays(i)
        x, y, _, yaw = pose_of(meta)
        pose_true = np.array([x, y, yaw])
        pose_init = pose_true if self.noise is None else initial_pose(
            self.experiment_seed, meta["sample_id"], pose_true, self.noise)
        prior = None
        if self.mono is not None:
            prior = derive_mono_prior(a["ground_depth"], a["ground_instance"],
                                      self.experiment_seed, meta["sample_id"], self.mono)
        item = make_item(meta, a, self.ground_size, self.sat_size, pose_init, prior)
        if self.keys is not None:
            item = {k: v for k, v in item.items() if k in self.keys}
        return item


def make_item(meta: dict, a: dict[str, np.ndarray], ground_size, sat_size,
              pose_init: np.ndarray | None = None, mono_prior: np.ndarray | None = None) -> dict:
    """One batch item (the schema of cross/data/batch.py) from a sample's meta.json and its
    `resize_sample` arrays; pose_init (x, y, yaw rad) defaults to the true pose."""
    cam, sat = cameras_at(meta, ground_size, sat_size)
    x, y, z, yaw = pose_of(meta)
    pose_true = np.array([x, y, yaw])
    pose_init = pose_true if pose_init is None else pose_init
    item = {
        "sample_id": meta["sample_id"],
        "ground_camera": cam,
        "ground": _rgb_tensor(a["ground"]),
        "cam_height": torch.tensor(z, dtype=torch.float32),
        "ground_depth": torch.from_numpy(np.ascontiguousarray(a["ground_depth"], np.float32))[None],
        "ground_semantic": torch.from_numpy(np.ascontiguousarray(a["ground_semantic"])),
        "ground_instance": torch.from_numpy(a["ground_instance"].astype(np.int32)),
        "sat": _rgb_tensor(a["sat"]),
        "sat_height": torch.from_numpy(np.ascontiguousarray(a["sat_height"], np.float32))[None],
        "sat_semantic": torch.from_numpy(np.ascontiguousarray(a["sat_semantic"])),
        "sat_center": torch.tensor(sat.center, dtype=torch.float32),
        "sat_mpp": torch.tensor(sat.mpp, dtype=torch.float32),
        "pose_true": torch.from_numpy(pose_true.astype(np.float32)),
        "pose_init": torch.from_numpy(np.asarray(pose_init, np.float32)),
    }
    if mono_prior is not None:
        item["mono_prior"] = torch.from_numpy(mono_prior)[None]
    return item


def _rgb_tensor(a: np.ndarray) -> torch.Tensor:
    """(3, H, W) uint8 -> float32 in [0, 1]. In numpy: single-threaded, so it does not slow to
    a crawl when torch's intra-op threads compete for busy cores (num_workers=0)."""
    return torch.from_numpy(np.divide(a, np.float32(255.0), dtype=np.float32))


def collate(items: list[dict]) -> dict:
    """Batch items: tensors stacked, 'sample_id' a list, 'ground_camera' one batched camera."""
    try:
        camera = stack_cameras([it["ground_camera"] for it in items])
    except ValueError as e:
        raise DatasetError(str(e)) from None
    out = {"sample_id": [it["sample_id"] for it in items], "ground_camera": camera}
    for k, v in items[0].items():
        if torch.is_tensor(v):
            out[k] = torch.stack([it[k] for it in items])
    return out
