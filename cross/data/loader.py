"""A torch `Dataset` over a SPEC dataset split, at a training resolution, with an HDF5 cache.

`CrossViewDataset(root, split, ground_size=(Wg, Hg), sat_size=S, ...)[i]` is an item: a dict
with the fields of `cross.data.batch.Batch` (shapes there) for one sample, without the batch dim
(`ground_camera` the sample's camera resized to Wg x Hg, `sample_id` a str; `pose_init` from
`derive.initial_pose`, equal to pose_true when noise is None; `mono_prior` only with
mono_prior=MonoPriorConfig(...)); `collate` stacks items into a `Batch`.

Resizing: cross/data/resize.py (exact for the cameras: K scales with the image). Cache:
`cache=PATH` stores every split sample at the training resolution in one HDF5 file
(cross/data/cache.py), opened lazily in each process (DataLoader workers included) and never
shared across a fork. Noisy poses and the mono prior are derived
per item from the cached ground truth, so one cache serves every experiment seed and noise.

`keys=(...)` returns only those keys (plus sample_id and ground_camera), e.g. `BATCH_KEYS`
(cross/data/batch.py: the fields the model reads); `cache_workers=N` builds the cache with N
processes.

Errors: a missing or damaged file raises `DatasetError` naming the file; meta.json files
(or the cache) are read when the Dataset is built, so most problems surface before training.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from simworld.dataset.errors import DatasetError
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_dataset_json, read_meta, split_ids
from simworld.geometry import stack_cameras

from cross.data.batch import Batch
from cross.data.cache import ARRAYS, build_cache
from cross.data.derive import MonoPriorConfig, NoiseSetting, initial_pose
from cross.data.derive import mono_prior as derive_mono_prior
from cross.data.resize import cameras_at, check_sizes, load_resized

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
            check_sizes(self.ground_size, sat_size, None)
            self.cache_path = build_cache(self.root, split, cache, self.ground_size, sat_size,
                                          workers=cache_workers)
            with h5py.File(self.cache_path, "r") as f:
                self.metas = [json.loads(m) for m in f["meta"].asstr()[()]]
        else:
            self.metas = [read_meta(self.root, sid, split) for sid in self.ids]
        for m in self.metas:
            check_sizes(self.ground_size, sat_size, m["ground"])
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
                self._h5 = {k: f[k] for k in ARRAYS}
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


def collate(items: list[dict]) -> Batch:
    """The `Batch` of items: tensors stacked, sample ids listed, the cameras batched."""
    try:
        camera = stack_cameras([it["ground_camera"] for it in items])
    except ValueError as e:
        raise DatasetError(str(e)) from None
    tensors = {k: torch.stack([it[k] for it in items]) for k, v in items[0].items()
               if torch.is_tensor(v)}
    return Batch(ground_camera=camera, sample_id=[it["sample_id"] for it in items], **tensors)
