"""Read a SPEC dataset back: dataset.json, meta.json and the arrays of one sample.

Every failure is a `DatasetError` naming the file (missing, damaged, wrong shape or dtype).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import DatasetError
from .io import read_json, read_npy, read_png
from .layout import (DATASET_JSON, META_JSON, SAMPLE_FILES, SEMI_FIELDS, SPLITS, SampleData,
                     sample_path, validate_meta)

_KIND_READ = {"rgb": (np.uint8, 3), "u8": (np.uint8, 2), "u16": (np.uint16, 2)}


def read_dataset_json(root: str | Path) -> dict:
    path = Path(root) / DATASET_JSON
    if not path.is_file():
        raise DatasetError(f"{path}: file is missing (is {root} a finished simworld dataset?).")
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("splits"), dict):
        raise DatasetError(f"{path}: has no 'splits' object.")
    return doc


def split_ids(doc: dict, split: str, root: str | Path = "") -> list[str]:
    if split not in doc["splits"]:
        raise DatasetError(f"{Path(root) / DATASET_JSON}: no split {split!r}; it has "
                           f"{sorted(doc['splits'])} (SPEC names: {list(SPLITS)}).")
    return list(doc["splits"][split])


def read_meta(root: str | Path, sample_id: str) -> dict:
    path = sample_path(root, sample_id, META_JSON)
    return validate_meta(read_json(path), str(path))


def read_array(root: str | Path, meta: dict, field: str) -> np.ndarray:
    """One array of a sample, checked against the size in its meta.json."""
    spec = SAMPLE_FILES[field]
    path = sample_path(root, meta["sample_id"], spec.name)
    if spec.kind == "f32":
        a = read_npy(path, np.float32)
    else:
        dtype, ndim = _KIND_READ[spec.kind]
        a = read_png(path, dtype, ndim)
    if spec.view == "ground":
        want = (meta["ground"]["height"], meta["ground"]["width"])
    else:
        want = (meta["satellite"]["size"],) * 2
    if a.shape[:2] != want:
        raise DatasetError(f"{path}: image is {a.shape[1]}x{a.shape[0]}, meta.json says "
                           f"{want[1]}x{want[0]}.")
    return a


def read_sample(root: str | Path, sample_id: str, fields: tuple[str, ...] | None = None) -> SampleData:
    """The sample as `SampleData`; `fields` limits which arrays are read (others are None)."""
    meta = read_meta(root, sample_id)
    semi = "semi_centers" in meta["satellite"]
    arrays = {}
    for f in SAMPLE_FILES:
        if f in SEMI_FIELDS and not semi:
            continue
        arrays[f] = read_array(root, meta, f) if fields is None or f in fields else None
    return SampleData(meta=meta, **arrays)
