"""Datasets of a `DataConfig`: the loader at its resolution and its cache file."""

from __future__ import annotations

from pathlib import Path


from cross.data.batch import BATCH_KEYS
from cross.data.config import DataConfig
from cross.data.derive import NoiseSetting
from cross.data.loader import CrossViewDataset


def cache_path(cfg: DataConfig, run_dir: Path, split: str, data_root: Path) -> Path | None:
    if not cfg.cache:
        return None
    run_dir, data_root = Path(run_dir), Path(data_root)
    base = Path(cfg.cache_dir) if cfg.cache_dir else run_dir
    w, h = cfg.ground_size
    return base / f"cache-{data_root.name}-{split}-{w}x{h}-{cfg.sat_size}.h5"


def make_dataset(cfg: DataConfig, data_root: Path, split: str, *, noise: NoiseSetting | None,
                 experiment_seed: int, cache: Path | None, mono: bool,
                 keys: tuple[str, ...] = BATCH_KEYS) -> CrossViewDataset:
    return CrossViewDataset(
        data_root, split, ground_size=tuple(cfg.ground_size), sat_size=cfg.sat_size,
        experiment_seed=experiment_seed, noise=noise,
        mono_prior=cfg.mono_prior if mono else None, cache=cache,
        keys=tuple(keys))

