"""Wall time per generation stage, summed per process: towns (building: terrain, roads,
settling, and serialising each town's USD / town.json / MJCF where it was built), town_files
(writing them), plan, render, encode (PNG / NPY), hash, write.

    with stage("render"):
        ...
    take()  ->  {"render": 1.23, ...}   (and resets)

Worker processes hand their `take()` back with each sample, so the driver's totals cover every
process: `generate` reports them as `_timing["stages"]` and benchmarks/generate.py prints them
per sample, which shows the next bottleneck.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import defaultdict

STAGES = ("towns", "town_files", "plan", "render", "encode", "hash", "write")
_TOTALS: defaultdict[str, float] = defaultdict(float)
_LOCK = threading.Lock()   # a generation worker writes samples in a second thread


@contextlib.contextmanager
def stage(name: str):
    t0 = time.perf_counter()
    try:
        yield
    finally:
        dt = time.perf_counter() - t0
        with _LOCK:
            _TOTALS[name] += dt


def take() -> dict[str, float]:
    """This process's totals since the last take (then reset)."""
    with _LOCK:
        out = dict(_TOTALS)
        _TOTALS.clear()
    return out


def add(totals: dict[str, float]) -> None:
    """Fold another process's `take()` into this one's totals."""
    with _LOCK:
        for k, v in totals.items():
            _TOTALS[k] += v
