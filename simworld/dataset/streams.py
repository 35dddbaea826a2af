"""Per-sample random streams: one generator per (seed, sample id, stream), order-free.

Each sample gets its own `np.random.SeedSequence([seed, sample_key(sample_id), stream])`, like
OrienterNet's `SeedSequence([seed, idx])` but keyed by the sample id (hashed stably with sha256)
instead of a position, so a draw does not depend on split order, `--limit` or the number of
workers. Streams keep independent uses apart: the experiments' pose noise and depth prior
(cross/data/derive.py) and the exports' draws (simworld/export/kitti.py).
"""

from __future__ import annotations

import hashlib

import numpy as np

_STREAMS = {"pose": 0, "mono": 1, "export": 2}


def sample_key(sample_id: str) -> int:
    """Stable 63-bit integer of a sample id (first 8 bytes of its sha256)."""
    return int.from_bytes(hashlib.sha256(sample_id.encode("utf-8")).digest()[:8], "big") >> 1


def sample_rng(seed: int, sample_id: str, stream: str) -> np.random.Generator:
    """The generator of one (experiment seed, sample id, stream)."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"experiment seed must be an integer >= 0, got {seed!r}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), sample_key(sample_id),
                                                         _STREAMS[stream]]))
