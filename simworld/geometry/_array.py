"""A tiny array namespace so the camera math is written once for numpy and torch.

Only the handful of functions the geometry needs are mapped; everything else (indexing,
arithmetic, broadcasting) is shared syntax. torch is imported lazily so numpy-only users
(rendering workers, exports) do not pay for it.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

_NUMPY = SimpleNamespace(
    name="numpy",
    sin=np.sin,
    cos=np.cos,
    atan2=np.arctan2,
    asin=np.arcsin,
    sqrt=np.sqrt,
    clip=np.clip,
    remainder=np.remainder,
    stack=lambda xs, axis=-1: np.stack(xs, axis=axis),
    ones_like=np.ones_like,
    zeros_like=np.zeros_like,
    abs=np.abs,
    where=np.where,
    clip_min=lambda x, lo: np.clip(x, lo, None),
    pi=math.pi,
)

_TORCH = None


def _torch_ns() -> SimpleNamespace:
    global _TORCH
    if _TORCH is None:
        import torch

        _TORCH = SimpleNamespace(
            name="torch",
            sin=torch.sin,
            cos=torch.cos,
            atan2=torch.atan2,
            asin=torch.asin,
            sqrt=torch.sqrt,
            clip=torch.clamp,
            remainder=torch.remainder,
            stack=lambda xs, axis=-1: torch.stack(xs, dim=axis),
            ones_like=torch.ones_like,
            zeros_like=torch.zeros_like,
            abs=torch.abs,
            where=torch.where,
            clip_min=lambda x, lo: torch.clamp(x, min=lo),
            pi=math.pi,
        )
    return _TORCH


def is_torch(a) -> bool:
    return type(a).__module__.startswith("torch")


def xp(*arrays) -> SimpleNamespace:
    """Namespace for the arrays given: torch if any is a tensor, else numpy."""
    return _torch_ns() if any(is_torch(a) for a in arrays) else _NUMPY


def as_array(value, like):
    """`value` as an array of the same library, dtype and device as `like`."""
    if is_torch(like):
        import torch

        return torch.as_tensor(value, dtype=like.dtype, device=like.device)
    return np.asarray(value, dtype=np.result_type(like, np.float32))
