"""Noisy yaw labels for 2-DoF weak supervision (`data.yaw_label_noise_deg`).

2-DoF weak training reads one true quantity, the yaw of pose_true (x, y are hidden). To study
how exact that label must be, each training sample's yaw label gets a fixed Gaussian offset:
one draw per (run seed, sample id), keyed like cross/data/derive.py's derivations
(`SeedSequence([seed, sample_key(sample_id), stream])`, its own stream), so the offset does
not depend on the batch, the step, the split order or the number of processes: a sample keeps
the same wrong label all through training, as a mislabelled sample of a real dataset would.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from simworld.dataset.streams import sample_key
from simworld.geometry import wrap_rad

from cross.data.batch import Batch

# derive.py's streams are 0 (pose), 1 (mono), 2 (export); this one stays clear of them
YAW_LABEL_STREAM = 1000


def yaw_label_offset_rad(seed: int, sample_id: str, sigma_deg: float) -> float:
    """The yaw label offset (radians) of one sample: N(0, sigma_deg) in degrees."""
    if sigma_deg == 0:
        return 0.0
    rng = np.random.default_rng(np.random.SeedSequence(
        [int(seed), sample_key(sample_id), YAW_LABEL_STREAM]))
    return math.radians(float(rng.standard_normal()) * sigma_deg)


def noisy_yaw_labels(batch: Batch, seed: int, sigma_deg: float) -> Batch:
    """A shallow copy of `batch` whose pose_true yaw (B,) is offset per sample and wrapped to
    (-pi, pi]; x, y and every other key are unchanged. Needs batch.sample_id (list of str)."""
    if sigma_deg == 0:
        return batch
    ids = batch.sample_id
    pose = batch.pose_true.clone()                                   # (B, 3)
    off = torch.tensor([yaw_label_offset_rad(seed, s, sigma_deg) for s in ids],
                       dtype=torch.float64)
    pose[:, 2] = wrap_rad(pose[:, 2].double() + off.to(pose.device)).to(pose.dtype)
    return batch.replace(pose_true=pose)
