"""Atomic checkpoints readable with `torch.load(..., weights_only=True)`.

A checkpoint is a dict of plain types and tensors only: {'step', 'model' (state dict),
'optim' (state dict), 'best_val' (float or None), 'best_step', 'config' (TrainConfig JSON
text), 'dataset_fingerprint', 'world_size'}. Saved to a temporary name in the same folder,
then `os.replace`d, so a crash never leaves a half-written `latest.pt` / `best.pt`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch

LATEST, BEST = "latest.pt", "best.pt"


def save_atomic(obj: dict, path: Path) -> None:
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def load(path: Path, map_location="cpu") -> dict:
    return torch.load(path, map_location=map_location, weights_only=True)


def save_with_config(src: Path, dst: Path, config: str) -> None:
    """Checkpoint `src` saved (atomically) to `dst` with its 'config' replaced by `config`: the
    same weights and step, now labelled with the config they are used under."""
    state = load(src)
    state["config"] = config
    save_atomic(state, dst)


def lr_at(step: int, base_lr: float, warmup: int, total: int, min_ratio: float = 0.0) -> float:
    """Learning rate of optimizer step `step` (0-based): linear warm-up, then cosine decay."""
    if warmup > 0 and step < warmup:
        return base_lr * (step + 1) / warmup
    span = max(1, total - warmup)
    t = min(1.0, (step - warmup) / span)
    return base_lr * (min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * t)))
