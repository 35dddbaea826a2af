"""The HDF5 cache of a split at a training resolution (`CrossViewDataset(cache=PATH)`).

Every split sample in one uncompressed HDF5 file, built once (written to a temporary name and
renamed; rebuilt when the dataset fingerprint, split or sizes differ), each file's sha256 checked
against meta.json while building; `workers` decode and resize in parallel processes.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import h5py
import numpy as np

from simworld.dataset.errors import DatasetError
from simworld.dataset.reader import read_dataset_json, read_meta, split_ids

from cross.data.resize import load_resized

CACHE_VERSION = 1
ARRAYS = ("ground", "ground_depth", "ground_semantic", "ground_instance", "sat", "sat_height",
          "sat_semantic")   # the datasets of a cache file, one row per sample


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
