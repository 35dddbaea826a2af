"""Read a SPEC dataset back: dataset.json, meta.json and the arrays of one sample.

Every failure is a `DatasetError` naming the file (missing, damaged, wrong shape or dtype).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simworld.dataset.errors import DatasetError
from simworld.dataset.io import (
    check_inside, read_bytes, read_json, read_npy, read_png, sha256_bytes,
)
from simworld.dataset.layout import (
    DATASET_JSON, META_JSON, SAMPLE_FILES, SEMI_FIELDS, SPLITS, SampleData, check_id, sample_path,
    validate_meta,
)

_KIND_READ = {"rgb": (np.uint8, 3), "u8": (np.uint8, 2), "u16": (np.uint16, 2)}
# Plausible value ranges of the float arrays (metres): far beyond any town, so only damage
# (or a hand-edited file) falls outside. Sky / void pixels hold 0 (SPEC section 2).
VALUE_RANGE = {"ground_depth": (0.0, 1.0e5), "satellite_height": (-1.0e4, 1.0e4)}


def read_dataset_json(root: str | Path) -> dict:
    """dataset.json with its splits checked: a {split: [sample id]} map of SPEC split names
    and plain sample ids, no id in two splits (each id's meta.json must agree: `read_meta`)."""
    path = Path(root) / DATASET_JSON
    if not path.is_file():
        raise DatasetError(f"{path}: file is missing (is {root} a finished simworld dataset?).")
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("splits"), dict):
        raise DatasetError(f"{path}: has no 'splits' object.")
    for name in doc["splits"]:
        if name not in SPLITS:
            raise DatasetError(f"{path}: unknown split {name!r}; expected {list(SPLITS)}.")
    problems, _ = split_problems(doc["splits"])
    if problems:
        raise DatasetError(f"{path}: {problems[0]}")
    return doc


def split_problems(splits: dict) -> tuple[list[str], dict[str, str]]:
    """(sentences, owner) for dataset.json's split lists: a split that is not a list, an id
    that is not a plain sample id, an id listed in two splits; owner = {sample id: split} of
    the ids that passed. Shared by the readers (which raise the first) and `verify`."""
    problems: list[str] = []
    owner: dict[str, str] = {}
    for name, ids in splits.items():
        if not isinstance(ids, list):
            problems.append(f"split {name!r} is not a list of sample ids.")
            continue
        for sid in ids:
            try:
                check_id(sid, f"split {name!r} lists sample id")
            except DatasetError as e:
                problems.append(str(e))
                continue
            if sid in owner:
                problems.append(f"sample {sid!r} is listed in both split {owner[sid]!r} and "
                                f"{name!r}.")
                continue
            owner[sid] = name
    return problems, owner


def split_ids(doc: dict, split: str, root: str | Path = "") -> list[str]:
    if split not in doc["splits"]:
        raise DatasetError(f"{Path(root) / DATASET_JSON}: no split {split!r}; it has "
                           f"{sorted(doc['splits'])} (SPEC names: {list(SPLITS)}).")
    return list(doc["splits"][split])


def read_meta(root: str | Path, sample_id: str, split: str | None = None) -> dict:
    """A sample's meta.json; with `split` (the split dataset.json lists it in) its own 'split'
    must agree, so a dataset.json edited to move test ids into train is refused."""
    check_id(sample_id, "sample id")
    path = sample_path(root, sample_id, META_JSON)
    check_inside(root, path)
    meta = validate_meta(read_json(path), str(path))
    if meta["sample_id"] != sample_id:
        raise DatasetError(f"{path}: says sample_id {meta['sample_id']!r}, expected "
                           f"{sample_id!r}.")
    if split is not None and meta["split"] != split:
        raise DatasetError(f"{path}: says split {meta['split']!r} but dataset.json lists the "
                           f"sample in {split!r}.")
    return meta


def read_array(root: str | Path, meta: dict, field: str, check_hash: bool = False) -> np.ndarray:
    """One array of a sample, checked against the size in its meta.json and (float arrays)
    for finite values in VALUE_RANGE; `check_hash` also compares the file's sha256 with the
    one meta.json lists."""
    spec = SAMPLE_FILES[field]
    path = sample_path(root, meta["sample_id"], spec.name)
    check_inside(root, path)
    data = None
    if check_hash:   # the bytes hashed are the bytes decoded: the file is read once
        want = (meta.get("files") or {}).get(spec.name)
        data = read_bytes(path)
        if want is not None and sha256_bytes(data) != want:
            raise DatasetError(f"{path}: its sha256 differs from the one in meta.json (the "
                               f"file was changed after it was written).")
    if spec.kind == "f32":
        a = read_npy(path, np.float32, data)
        lo, hi = VALUE_RANGE.get(field, (-np.inf, np.inf))
        bad = ~np.isfinite(a) | (a < lo) | (a > hi)
        if bad.any():
            v = a[bad].flat[0]
            raise DatasetError(f"{path}: holds {int(bad.sum())} value(s) outside [{lo:g}, "
                               f"{hi:g}] or not finite (e.g. {v!r}); refused.")
    else:
        dtype, ndim = _KIND_READ[spec.kind]
        a = read_png(path, dtype, ndim, data)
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
