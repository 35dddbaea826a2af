"""Predictions of one evaluation setting: search every sample of a split, one record each.

Record (one JSON line of predictions-SPLIT.jsonl):
{"sample_id", "split", "setting", "orientation_noise_deg", "translation_noise_m", "search",
 "pred": {"x", "y", "yaw_rad"}, "true": {...}, "init": {...}, "sat_center": {"x", "y"},
 "score", "loc_err_m", "ori_err_deg", "lateral_m", "longitudinal_m", "infer_s"}
(metres, radians, world frame; errors per SPEC section 5; sat_center = the satellite tile's
centre; infer_s = the batch's inference seconds / B).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from cross.data.batch import BATCH_KEYS
from cross.data.config import DataConfig
from cross.data.datasets import cache_path, make_dataset
from cross.data.derive import NoiseSetting
from cross.data.loader import collate
from cross.evaluation.config import EvalConfig, EvalSetting, search_config
from cross.evaluation.metrics import pose_errors
from cross.models.inference import localize

EVAL_KEYS = tuple(k for k in BATCH_KEYS if k != "mono_prior")   # what the search reads


def eval_dataset(data: DataConfig, evaluation: EvalConfig, data_root: Path, split: str,
                 setting: EvalSetting, cache_dir: Path | None, keys: tuple[str, ...] = EVAL_KEYS):
    """`split` at `data`'s resolution with the setting's initial-pose noise (seeded by
    evaluation.noise_seed); the HDF5 cache lives in `cache_dir` (None: no cache)."""
    noise = NoiseSetting(translation_m=setting.translation_noise_m,
                         orientation_deg=setting.orientation_noise_deg)
    cache = cache_path(data, cache_dir, split, data_root) if cache_dir is not None else None
    return make_dataset(data, data_root, split, noise=noise, experiment_seed=evaluation.noise_seed,
                        cache=cache, mono=False, keys=keys)


def sync_device(device: torch.device) -> None:
    """Wait for queued CUDA work (so timings measure it); a no-op on the CPU."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _pose_dict(p) -> dict:
    return {"x": float(p[0]), "y": float(p[1]), "yaw_rad": float(p[2])}


def subset_indices(n: int, k: int, how: str = "first") -> list[int]:
    """k of a split's n sample positions (k <= n): the first k, or k evenly spaced (floor(i n / k),
    the first sample included)."""
    if not 0 < k <= n:
        raise ValueError(f"need 0 < k <= n, got k={k}, n={n}")
    if how == "first":
        return list(range(k))
    if how == "spread":
        return [i * n // k for i in range(k)]
    raise ValueError(f"unknown subset {how!r}: expected 'first' or 'spread'")


@torch.no_grad()
def predict(model, ds, evaluation: EvalConfig, setting: EvalSetting, split: str,
            device: torch.device, max_samples: int | None = None,
            progress: bool = False, num_workers: int = 0, start: int = 0,
            on_batch: Callable[[list[dict]], None] | None = None) -> list[dict]:
    """Localize every sample of `ds` (or max_samples of them, `evaluation.subset` says which)
    under `setting`, batches of evaluation.batch_size loaded by `num_workers` DataLoader
    workers. `start`: skip the first `start` of those samples (a resumed evaluation that
    holds their records; a multiple of the batch size keeps every batch as it was);
    `on_batch` receives each batch's records as they are made."""
    scfg = search_config(evaluation.search, setting)
    positions = list(range(len(ds)))
    if max_samples is not None and max_samples < len(ds):
        positions = subset_indices(len(ds), max_samples, evaluation.subset)
    if start:
        positions = positions[start:]
    if len(positions) < len(ds):
        ds = Subset(ds, positions)
    loader = DataLoader(ds, batch_size=evaluation.batch_size, shuffle=False, collate_fn=collate,
                        num_workers=num_workers)
    was_training = model.training
    model.eval()
    records = []
    it = loader
    if progress:
        it = tqdm(loader, desc=f"eval {split} {setting.name}", unit="batch", leave=False)
    for batch in it:
        batch = batch.to(device)
        sync_device(device)
        t0 = time.perf_counter()
        res = localize(model, batch, scfg)
        sync_device(device)
        dt = time.perf_counter() - t0
        pred = res.pose.double().cpu().numpy()
        true = batch.pose_true.double().cpu().numpy()
        init = batch.pose_init.double().cpu().numpy()
        centre = batch.sat_center.double().cpu().numpy()
        err = pose_errors(pred, true)
        B = len(pred)
        made = []
        for i in range(B):
            made.append({
                "sample_id": batch.sample_id[i], "split": split, "setting": setting.name,
                **setting.key(),
                "pred": _pose_dict(pred[i]), "true": _pose_dict(true[i]),
                "init": _pose_dict(init[i]),
                "sat_center": {"x": float(centre[i, 0]), "y": float(centre[i, 1])},
                "score": float(res.score[i]),
                **{k: float(v[i]) for k, v in err.items()},
                "infer_s": dt / B,
            })
        records += made
        if on_batch is not None:
            on_batch(made)
    model.train(was_training)
    return records
