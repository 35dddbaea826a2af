"""Generation throughput: samples/s for tiny / kitti-like / vigor-like with 1 and 2 workers,
town build + planning apart from render + write, then the loader's samples/s on the result.

    python benchmarks/generate.py [--scenarios tiny,kitti-like,vigor-like] [--limits 12,40,40]
                                  [--workers 1,2] [--executors process[,ray]] [--batch 8]
                                  [--keep DIR]

Each run is `simworld.generate.generate(scenario, out, workers=W, limit=N)` into a fresh
folder (--limit samples equal the full run's, so any subset is representative). Columns:
`towns+plan s` is building the towns, writing their files and planning the samples;
`render+write s` is rendering and writing the samples (worker start-up included);
`samples/s` is rendered samples per render+write second, `end-to-end` per total second.
Runs with different worker counts / executors must give one fingerprint (checked).

The loader part times `CrossViewDataset` (cross.data.loader) over the train split of each
scenario's dataset at a training resolution, from the PNG folders and from its HDF5 cache, with
0 and 2 DataLoader workers, using `throughput` from benchmarks/loader.py (which benchmarks
the loader at larger sizes on a synthetic dataset). With `--executors ...,ray` a local Ray
instance (one CPU per worker) is started once beforehand, so its start-up is not counted.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# training resolutions for the loader part: (ground WxH, satellite px); None = as stored
LOADER_SIZES = {
    "tiny": (None, None),
    "kitti-like": ((616, 184), 256),
    "vigor-like": ((512, 256), 256),
}


def _loader_bench():
    spec = importlib.util.spec_from_file_location("bench_loader", ROOT / "benchmarks" / "loader.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _csv(text: str, cast=str) -> list:
    return [cast(t) for t in text.split(",") if t]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=_csv, default=["tiny", "kitti-like", "vigor-like"])
    ap.add_argument("--limits", type=lambda t: _csv(t, int), default=[12, 40, 40],
                    help="samples per scenario (one value, or one per scenario)")
    ap.add_argument("--workers", type=lambda t: _csv(t, int), default=[1, 2])
    ap.add_argument("--executors", type=_csv, default=["process"])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--no-loader", action="store_true", help="skip the loader part")
    ap.add_argument("--keep", default=None, help="write the datasets here instead of a temp dir")
    args = ap.parse_args()
    limits = args.limits * len(args.scenarios) if len(args.limits) == 1 else args.limits
    if len(limits) != len(args.scenarios):
        ap.error("--limits: give one value or one per scenario")

    import torch

    from simworld.generate import generate

    from cross.data.loader import CrossViewDataset

    torch.set_num_threads(1)
    if "ray" in args.executors:
        import ray
        t0 = time.perf_counter()
        ray.init(address="local", num_cpus=max(args.workers), include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
        print(f"started a local Ray instance ({max(args.workers)} CPUs) in "
              f"{time.perf_counter() - t0:.1f} s (not counted below)")

    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start")
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="simworld-bench-"))
    gen_rows, load_rows, stage_rows = [], [], []
    try:
        for scen, limit in zip(args.scenarios, limits):
            path = ROOT / "scenarios" / f"{scen}.yaml"
            prints, first = set(), None
            for executor in args.executors:
                for w in args.workers:
                    out = tmp / f"{scen}-{executor}-w{w}"
                    shutil.rmtree(out, ignore_errors=True)
                    doc = generate(path, out, workers=w, limit=limit, progress=False,
                                   executor=executor)
                    t = doc["_timing"]
                    total = t["towns_s"] + t["render_s"]
                    gen_rows.append((scen, executor, w, t["rendered"], t["towns_s"], t["render_s"],
                                     t["rendered"] / t["render_s"], t["rendered"] / total))
                    stage_rows.append((scen, executor, w, t["rendered"], t["stages"],
                                       t["rendered"] / t["render_s"]))
                    prints.add(doc["fingerprint"])
                    first = first or out
                    print("  " + _fmt_gen(gen_rows[-1]), flush=True)
            same = "same" if len(prints) == 1 else f"DIFFERENT ({len(prints)})"
            print(f"  {scen}: fingerprint across runs {same}", flush=True)
            if args.no_loader:
                continue
            lb = _loader_bench()
            gsize, ssize = LOADER_SIZES.get(scen, (None, None))
            folder = CrossViewDataset(first, "train", ground_size=gsize, sat_size=ssize)
            t0 = time.perf_counter()
            cached = CrossViewDataset(first, "train", ground_size=gsize, sat_size=ssize,
                                      cache=tmp / f"{scen}-train.h5")
            t_cache = time.perf_counter() - t0
            size = "stored" if gsize is None else f"{gsize[0]}x{gsize[1]}/{ssize}"
            for name, ds in (("folder", folder), ("cache", cached)):
                for lw in (0, 2):
                    passes = max(2, -(-64 // len(ds)))  # at least 64 samples timed
                    load_rows.append((scen, len(ds), size, name, lw,
                                      lb.throughput(ds, lw, args.batch, passes)))
                    print("  " + _fmt_load(load_rows[-1]), flush=True)
            print(f"  {scen}: HDF5 cache of {len(ds)} train samples built in {t_cache:.1f} s",
                  flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
        if "ray" in args.executors:
            import ray
            ray.shutdown()

    print(f"\ngeneration (load average {os.getloadavg()[0]:.1f} at end)")
    print(_GEN_HEAD)
    for r in gen_rows:
        print(_fmt_gen(r))
    print("\nstages (simworld.stages: seconds summed over every process; towns, town files and "
          "plan per run, the rest per sample). render-bound = workers / render s per sample, "
          "the rate if rendering were all a worker did; ratio = samples/s / render-bound")
    print(_STAGE_HEAD)
    for r in stage_rows:
        print(_fmt_stages(r))
    if load_rows:
        print("\nloader (CrossViewDataset, train split, batch "
              f"{args.batch}; DataLoader workers 0 and 2)")
        print(_LOAD_HEAD)
        for r in load_rows:
            print(_fmt_load(r))


_GEN_HEAD = (f"{'scenario':<11} {'executor':<8} {'workers':>7} {'samples':>7} {'towns+plan s':>12} "
             f"{'render+write s':>14} {'samples/s':>9} {'end-to-end':>10}")
_LOAD_HEAD = (f"{'scenario':<11} {'samples':>7} {'size':<13} {'source':<7} {'workers':>7} "
              f"{'samples/s':>9}")


_STAGE_HEAD = (f"{'scenario':<11} {'executor':<8} {'workers':>7} {'towns s':>8} {'files s':>8} "
               f"{'plan s':>7} {'render':>8} {'encode':>8} {'hash':>8} {'write':>8} "
               f"{'render-bound/s':>14} {'ratio':>6}")


def _fmt_stages(r) -> str:
    scen, ex, w, n, st, sps = r
    per = {k: st.get(k, 0.0) / max(1, n) for k in ("render", "encode", "hash", "write")}
    bound = w / per["render"] if per["render"] > 0 else float("nan")
    return (f"{scen:<11} {ex:<8} {w:>7} {st.get('towns', 0):>8.1f} {st.get('town_files', 0):>8.1f} "
            f"{st.get('plan', 0):>7.1f} {per['render']:>8.3f} {per['encode']:>8.3f} "
            f"{per['hash']:>8.3f} {per['write']:>8.3f} {bound:>14.2f} {sps / bound:>6.2f}")


def _fmt_gen(r) -> str:
    scen, ex, w, n, ts, tr, sps, e2e = r
    return (f"{scen:<11} {ex:<8} {w:>7} {n:>7} {ts:>12.1f} {tr:>14.1f} {sps:>9.2f} "
            f"{e2e:>10.2f}")


def _fmt_load(r) -> str:
    scen, n, size, name, w, sps = r
    return f"{scen:<11} {n:>7} {size:<13} {name:<7} {w:>7} {sps:>9.1f}"


if __name__ == "__main__":
    main()
