"""Datasets and the deterministic batch order of training.

The order is a pure function of (seed, step): epoch e shuffles the split with
`torch.randperm(n, generator=Generator().manual_seed(seed * 7919 + e))` and step s takes global
batch s % steps_per_epoch of epoch s // steps_per_epoch (drop_last). A DDP process of rank r
takes its contiguous slice of every global batch, so 1 process with batch B sees the same
samples as W processes with B / W each, and `--resume` at step s continues the same order.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch.utils.data import DataLoader, Sampler

from simworld.dataset.derive import NoiseSetting
from simworld.dataset.loader import BATCH_KEYS, CrossViewDataset, collate

from .config import TrainConfig

EXTRA_KEYS = ("sample_id",)
# The exact depth rides along for the trainer's health figures only (cross/train/health.py);
# the loss never reads it.
TRAIN_KEYS = BATCH_KEYS + ("ground_depth",)


def cache_path(cfg: TrainConfig, run_dir: Path, split: str, data_root: Path) -> Path | None:
    if not cfg.data.cache:
        return None
    run_dir, data_root = Path(run_dir), Path(data_root)
    base = Path(cfg.data.cache_dir) if cfg.data.cache_dir else run_dir
    w, h = cfg.data.ground_size
    return base / f"cache-{data_root.name}-{split}-{w}x{h}-{cfg.data.sat_size}.h5"


def make_dataset(cfg: TrainConfig, data_root: Path, split: str, *, noise: NoiseSetting | None,
                 experiment_seed: int, cache: Path | None, mono: bool,
                 keys: tuple[str, ...] = BATCH_KEYS) -> CrossViewDataset:
    return CrossViewDataset(
        data_root, split, ground_size=tuple(cfg.data.ground_size), sat_size=cfg.data.sat_size,
        experiment_seed=experiment_seed, noise=noise,
        mono_prior=cfg.data.mono_prior if mono else None, cache=cache,
        keys=tuple(keys) + EXTRA_KEYS)


def train_dataset(cfg: TrainConfig, data_root: Path, run_dir: Path) -> CrossViewDataset:
    noise = NoiseSetting(translation_m=cfg.data.translation_noise_m,
                         orientation_deg=cfg.data.orientation_noise_deg)
    use_mono = cfg.data.mono_prior is not None and cfg.loss.mono_weight > 0
    return make_dataset(cfg, data_root, cfg.data.train_split, noise=noise,
                        experiment_seed=cfg.seed, mono=use_mono,
                        cache=cache_path(cfg, run_dir, cfg.data.train_split, data_root),
                        keys=TRAIN_KEYS)


def epoch_permutation(n: int, seed: int, epoch: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed * 7919 + epoch)
    return torch.randperm(n, generator=g)


class StepBatchSampler(Sampler):
    """Yields this rank's sample indices for steps start, start + 1, ..., stop - 1."""

    def __init__(self, n: int, global_batch: int, seed: int, start: int, stop: int,
                 rank: int = 0, world: int = 1):
        self.n, self.B, self.seed = n, global_batch, seed
        self.start, self.stop, self.rank, self.world = start, stop, rank, world
        self.per_epoch = n // global_batch
        if self.per_epoch < 1:
            raise ValueError(f"batch size {global_batch} exceeds the {n} training samples")

    def indices(self, step: int) -> list[int]:
        epoch, k = divmod(step, self.per_epoch)
        perm = epoch_permutation(self.n, self.seed, epoch)
        glob = perm[k * self.B:(k + 1) * self.B]
        local = self.B // self.world
        return glob[self.rank * local:(self.rank + 1) * local].tolist()

    def __iter__(self):
        for s in range(self.start, self.stop):
            yield self.indices(s)

    def __len__(self) -> int:
        return max(0, self.stop - self.start)


def train_loader(ds: CrossViewDataset, cfg: TrainConfig, start: int, stop: int,
                 rank: int = 0, world: int = 1) -> DataLoader:
    sampler = StepBatchSampler(len(ds), cfg.optim.batch_size, cfg.seed, start, stop, rank, world)
    g = torch.Generator().manual_seed(cfg.seed)
    return DataLoader(ds, batch_sampler=sampler, collate_fn=collate,
                      num_workers=cfg.data.num_workers, generator=g,
                      persistent_workers=False)


def to_device(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v
            for k, v in batch.items()}
