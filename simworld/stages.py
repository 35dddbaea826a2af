"""Wall time per generation stage, summed per process: towns (building: terrain, roads,
settling), town_files (USD, town.json), plan, render, encode (PNG / NPY), hash, write.

    with stage("render"):
        ...
    take()  ->  {"render": 1.23, ...}   (and resets)

Worker processes hand their `take()` back with each sample, so the driver's totals cover every
process: `generate` reports them as `_timing["stages"]` and benchmarks/generate.py prints them
per sample, which shows the next bottleneck.
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict

STAGES = ("towns", "town_files", "plan", "render", "encode", "hash", "write")
_TOTALS: defaultdict[str, float] = defaultdict(float)


@contextlib.contextmanager
def stage(name: str):
    t0 = time.perf_counter()
    try:
        yield
    finally:
        _TOTALS[name] += time.perf_counter() - t0


def take() -> dict[str, float]:
    """This process's totals since the last take (then reset)."""
    out = dict(_TOTALS)
    _TOTALS.clear()
    return out


def add(totals: dict[str, float]) -> None:
    """Fold another process's `take()` into this one's totals."""
    for k, v in totals.items():
        _TOTALS[k] += v
