"""Atomic checkpoints readable with `torch.load(..., weights_only=True)`.

A checkpoint is a dict of plain types and tensors only: {'step', 'model' (state dict),
'optim' (state dict), 'best_val' (float or None), 'best_step', 'config' (TrainConfig JSON
text), 'dataset_fingerprint', 'world_size'} and, with optim.ema_decay, 'train_model'.
Saved to a temporary name in the same folder, then `os.replace`d, so a crash never leaves a
half-written `latest.pt` / `best.pt`. The trainer writes `best.pt` before `latest.pt`, and
`reconcile_best` repairs the pair on resume, so `best.pt` always holds the best validated step
that `latest.pt` knows of.
Non-finite weights are never written, and `load` refuses files this tool did not write.
"""

from __future__ import annotations

import math
import os
import pickle
import warnings
import zipfile
from pathlib import Path

import torch

from simworld.config import ConfigError

LATEST, BEST = "latest.pt", "best.pt"
TRAIN_MODEL = "train_model"   # with optim.ema_decay: the trained weights ('model' is their average)
KEYS = ("step", "model", "optim", "best_val", "best_step", "config", "dataset_fingerprint")


class CheckpointError(ConfigError):
    """A checkpoint file that cannot be used; the message is one sentence naming it."""


def nonfinite_tensors(state_dict: dict) -> list[str]:
    """Names of the floating-point tensors of a state dict holding NaN or inf."""
    return [k for k, v in state_dict.items()
            if torch.is_tensor(v) and v.is_floating_point() and not torch.isfinite(v).all()]


def save_atomic(obj: dict, path: Path) -> None:
    path = Path(path)
    bad = nonfinite_tensors(obj.get("model", {}))
    if bad:
        raise CheckpointError(f"{path}: not written, the weights {', '.join(bad[:3])} are not "
                              f"finite.")
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    except RuntimeError as e:   # torch's writer reports a full disk as RuntimeError
        raise CheckpointError(f"{path}: could not be written ({str(e).splitlines()[0]}); the "
                              f"previous checkpoint is kept.") from None
    finally:
        tmp.unlink(missing_ok=True)


def load(path: Path, map_location="cpu", check_finite: bool = False) -> dict:
    """The checkpoint at `path`. An empty, truncated or foreign file (including a pickle that
    would need `weights_only=False`: it is never unpickled) is one CheckpointError; with
    `check_finite`, so are non-finite weights."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file.")
    try:
        with warnings.catch_warnings():   # torch's remarks on foreign pickles: we refuse them
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, ValueError,
            KeyError, AttributeError, TypeError, IndexError, OSError) as e:
        what = "it is empty" if path.stat().st_size == 0 else type(e).__name__
        raise CheckpointError(f"{path}: not a checkpoint this tool wrote ({what}); it was "
                              f"not loaded. Delete it, or resume from another run.") from None
    if not isinstance(state, dict) or any(k not in state for k in KEYS):
        raise CheckpointError(f"{path}: not a checkpoint this tool wrote (keys "
                              f"{', '.join(KEYS)} expected).")
    if check_finite:
        bad = nonfinite_tensors(state["model"])
        if bad:
            raise CheckpointError(f"{path}: the weights {', '.join(bad[:3])} are not finite; "
                                  f"this checkpoint cannot be evaluated.")
    return state


def clean_stale_tmp(run_dir: Path) -> None:
    """Remove the temporary files of checkpoint writes a kill interrupted."""
    for name in (LATEST, BEST):
        for tmp in Path(run_dir).glob(f".{name}.tmp-*"):
            tmp.unlink(missing_ok=True)


def reconcile_best(run_dir: Path, state: dict) -> dict:
    """Make `best.pt` and the resumed `latest.pt` state agree after a kill between writes.

    best.pt ahead of latest.pt (killed after the best write): latest's best figures are raised
    to best.pt's, so the replayed validation of that step does not count as new. best.pt
    behind (killed before it, runs of older versions): if latest.pt is itself the best step,
    it is copied to best.pt. Returns the state with the reconciled 'best_val' / 'best_step'.
    """
    run_dir = Path(run_dir)
    best_path, latest_step = run_dir / BEST, int(state["step"])
    best = load(best_path) if best_path.is_file() else None
    best_step = state["best_step"]
    if best is not None and (best_step is None or int(best["step"]) > int(best_step)):
        return {**state, "best_val": best["best_val"], "best_step": int(best["step"])}
    if best_step is not None and int(best_step) == latest_step and (
            best is None or int(best["step"]) < latest_step):
        save_atomic(state, best_path)
    return state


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
