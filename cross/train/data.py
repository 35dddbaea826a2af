"""Datasets and the deterministic batch order of training.

The order is a pure function of (seed, step): epoch e shuffles the split with
`torch.randperm(n, generator=Generator().manual_seed(seed * 7919 + e))` and step s takes global
batch s % steps_per_epoch of epoch s // steps_per_epoch (drop_last). With `data.town_batches`
the epoch's permutation is cut into batches town by town (each town's samples in permutation
order, its last partial batch dropped) and the batches are shuffled with the same generator,
so every batch holds one town. A DDP process of rank r takes its contiguous slice of every
global batch, so 1 process with batch B sees the same samples as W processes with B / W each,
and `--resume` at step s continues the same order.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch.utils.data import DataLoader, Sampler

from simworld.config import ConfigError
from simworld.dataset.errors import DatasetError
from simworld.dataset.reader import read_dataset_json, split_ids

from cross.data.batch import BATCH_KEYS
from cross.data.datasets import cache_path, make_dataset
from cross.data.derive import NoiseSetting
from cross.data.loader import CrossViewDataset, collate
from cross.train.config import TrainConfig

# The exact depth rides along for the trainer's health figures only (cross/train/health.py);
# the loss never reads it.
TRAIN_KEYS = BATCH_KEYS + ("ground_depth",)


def check_dataset(cfg: TrainConfig, data_root: Path) -> dict:
    """dataset.json readable and the train / val splits present (ConfigError otherwise)."""
    try:
        doc = read_dataset_json(data_root)
        for split in (cfg.data.train_split, cfg.data.val_split):
            if not split_ids(doc, split, data_root):
                raise ConfigError(f"{data_root}: split '{split}' has no samples.")
    except DatasetError as e:
        raise ConfigError(str(e)) from None
    return doc


def train_dataset(cfg: TrainConfig, data_root: Path, run_dir: Path) -> CrossViewDataset:
    noise = NoiseSetting(translation_m=cfg.data.translation_noise_m,
                         orientation_deg=cfg.data.orientation_noise_deg)
    use_mono = cfg.data.mono_prior is not None and cfg.loss.mono_weight > 0
    return make_dataset(cfg.data, data_root, cfg.data.train_split, noise=noise,
                        experiment_seed=cfg.seed, mono=use_mono,
                        cache=cache_path(cfg.data, run_dir, cfg.data.train_split, data_root),
                        keys=TRAIN_KEYS)


def epoch_generator(seed: int, epoch: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed * 7919 + epoch)


def epoch_permutation(n: int, seed: int, epoch: int) -> torch.Tensor:
    return torch.randperm(n, generator=epoch_generator(seed, epoch))


def grouped_batches(perm: torch.Tensor, groups: torch.Tensor, B: int,
                    g: torch.Generator) -> torch.Tensor:
    """(n_batches, B) batches of `perm`'s indices, each from one group (`groups[i]` of index
    i), each group's in `perm` order with its last partial batch dropped; the batches in an
    order drawn from `g`."""
    chunks = []
    for gid in torch.unique(groups).tolist():   # ascending: deterministic
        mine = perm[groups[perm] == gid]
        k = len(mine) // B
        if k:
            chunks.append(mine[:k * B].view(k, B))
    batches = torch.cat(chunks)
    return batches[torch.randperm(len(batches), generator=g)]


class StepBatchSampler(Sampler):
    """Yields this rank's sample indices for steps start, start + 1, ..., stop - 1; with
    `groups` (a group id per sample) every batch from one group."""

    def __init__(self, n: int, global_batch: int, seed: int, start: int, stop: int,
                 rank: int = 0, world: int = 1, groups: list[int] | None = None):
        self.n, self.B, self.seed = n, global_batch, seed
        self.start, self.stop, self.rank, self.world = start, stop, rank, world
        self.groups = None if groups is None else torch.as_tensor(groups)
        if self.groups is None:
            self.per_epoch = n // global_batch
        else:
            self.per_epoch = int(sum(c // global_batch for c in
                                     torch.unique(self.groups, return_counts=True)[1].tolist()))
        if self.per_epoch < 1:
            raise ValueError(f"batch size {global_batch} exceeds the {n} training samples"
                             + ("" if groups is None else " of every town"))

    def indices(self, step: int) -> list[int]:
        epoch, k = divmod(step, self.per_epoch)
        if self.groups is None:
            perm = epoch_permutation(self.n, self.seed, epoch)
            glob = perm[k * self.B:(k + 1) * self.B]
        else:
            g = epoch_generator(self.seed, epoch)   # the permutation, then the batch order
            perm = torch.randperm(self.n, generator=g)
            glob = grouped_batches(perm, self.groups, self.B, g)[k]
        local = self.B // self.world
        return glob[self.rank * local:(self.rank + 1) * local].tolist()

    def __iter__(self):
        for s in range(self.start, self.stop):
            yield self.indices(s)

    def __len__(self) -> int:
        return max(0, self.stop - self.start)


def train_loader(ds: CrossViewDataset, cfg: TrainConfig, start: int, stop: int,
                 rank: int = 0, world: int = 1) -> DataLoader:
    groups = None
    if cfg.data.town_batches:
        towns = sorted({m["town_id"] for m in ds.metas})
        groups = [towns.index(m["town_id"]) for m in ds.metas]
    sampler = StepBatchSampler(len(ds), cfg.optim.batch_size, cfg.seed, start, stop, rank, world,
                               groups)
    g = torch.Generator().manual_seed(cfg.seed)
    return DataLoader(ds, batch_sampler=sampler, collate_fn=collate,
                      num_workers=cfg.data.num_workers, generator=g,
                      persistent_workers=False)
