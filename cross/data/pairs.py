"""Batches from the in-memory pairs of the simulator's library API (`simworld.api`).

    pair = simworld.load_town("tiny").pair(pose, offset_m=(3.0, -2.0))
    batch = cross.to_batch([pair], ground_size=(128, 64), sat_size=128)
"""

from __future__ import annotations

import numpy as np

from simworld.api import Pair

from cross.data.batch import Batch
from cross.data.loader import collate, make_item
from cross.data.resize import resize_sample


def to_batch(pairs: list[Pair], ground_size: tuple[int, int] | None = None,
             sat_size: int | None = None, pose_init: list | None = None) -> Batch:
    """The `Batch` CROSS consumes from in-memory pairs of `simworld.api`, resized as the
    dataset loader does (its `make_item`, so the two agree exactly); `pose_init`: per pair
    (x, y, yaw rad), default the true pose."""
    items = []
    for i, p in enumerate(pairs):
        fields = {"ground_rgb": p.ground.rgb, "ground_depth": p.ground.depth,
                  "ground_semantic": p.ground.semantic, "ground_instance": p.ground.instance,
                  "satellite_rgb": p.satellite.rgb, "satellite_height": p.satellite.depth,
                  "satellite_semantic": p.satellite.semantic}
        meta = p.meta()
        a = resize_sample(fields.__getitem__, meta, ground_size, sat_size)
        init = None if pose_init is None else np.asarray(pose_init[i], np.float64)
        items.append(make_item(meta, a, ground_size, sat_size, init))
    return collate(items)
