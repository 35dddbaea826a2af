"""Loader throughput: samples/s from the PNG folders vs the HDF5 cache, 0 and 2 workers.

    python benchmarks/loader.py [--n 64] [--stored 1024x512] [--ground 512x256] [--sat-stored 512]
                                [--sat 256] [--model equirect] [--mono] [--batch 8]

Builds a synthetic dataset (simworld.dataset.synthetic) of N samples at the stored sizes in a
temporary folder, then times full passes of a DataLoader at the training sizes: every key, and
only the keys cross/data/batch.py reads (`keys=BATCH_KEYS`, less to ship from worker processes).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.data import DataLoader

from simworld.dataset.synthetic import make_sample, write_towns
from simworld.dataset.writer import DatasetWriter
from simworld.geometry import GROUND_CAMERAS

from cross.data.batch import BATCH_KEYS
from cross.data.derive import MonoPriorConfig, NoiseSetting
from cross.data.loader import CrossViewDataset, collate


def _size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def throughput(ds, workers: int, batch: int, passes: int = 2) -> float:
    dl = DataLoader(ds, batch_size=batch, num_workers=workers, collate_fn=collate,
                    persistent_workers=workers > 0, shuffle=False)
    for _ in dl:  # warm-up pass: worker start-up, page cache, lazy HDF5 opens
        break
    t0 = time.perf_counter()
    n = 0
    for _ in range(passes):
        for b in dl:
            n += len(b.sample_id)
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--model", default="equirect", choices=list(GROUND_CAMERAS))
    ap.add_argument("--stored", type=_size, default=(1024, 512))
    ap.add_argument("--ground", type=_size, default=(512, 256))
    ap.add_argument("--sat-stored", type=int, default=512)
    ap.add_argument("--sat", type=int, default=256)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--mono", action="store_true", help="also derive the mono depth prior per item")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as in DataLoader workers; on 2 busy cores 2 threads thrash
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ds"
        scen = {"name": "bench"}
        t0 = time.perf_counter()
        w = DatasetWriter.create(root, scen)
        ids = []
        for i in range(args.n):
            s = make_sample(f"b{i:05d}", model=args.model, width=args.stored[0], height=args.stored[1],
                            sat_size=args.sat_stored, seed=i)
            w.write_sample(s)
            ids.append(s.sample_id)
        write_towns(w, [{"town_id": "town0"}])
        w.finalize(scen, {"train": ids}, "bench")
        print(f"wrote {args.n} samples ({args.model} {args.stored[0]}x{args.stored[1]}, sat "
              f"{args.sat_stored}) in {time.perf_counter() - t0:.1f} s")
        kw = dict(ground_size=args.ground, sat_size=args.sat,
                  noise=NoiseSetting(translation_m=20, orientation_deg=180),
                  mono_prior=MonoPriorConfig() if args.mono else None)
        t0 = time.perf_counter()
        cached = CrossViewDataset(root, "train", cache=Path(tmp) / "train.h5", cache_workers=2, **kw)
        print(f"built cache (2 processes) at ground {args.ground[0]}x{args.ground[1]}, sat {args.sat} in "
              f"{time.perf_counter() - t0:.1f} s")
        folder = CrossViewDataset(root, "train", **kw)
        slim = CrossViewDataset(root, "train", cache=Path(tmp) / "train.h5", keys=BATCH_KEYS, **kw)
        print(f"{'source':<12} {'workers':>7} {'samples/s':>10}")
        for name, ds in (("folder", folder), ("cache", cached), ("cache+keys", slim)):
            for workers in (0, 2):
                print(f"{name:<12} {workers:>7} {throughput(ds, workers, args.batch):>10.1f}")


if __name__ == "__main__":
    main()
