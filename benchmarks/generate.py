"""Generation throughput: samples/s for tiny / kitti-like / vigor-like with 1 and 2 workers,
town build + planning apart from render + write, then the loader's samples/s on the result.

    python benchmarks/generate.py [--scenarios tiny,kitti-like,vigor-like] [--limits 12,40,40]
                                  [--workers 1,2] [--executors process[,ray]] [--batch 8]
                                  [--no-loader] [--pair-seconds 4] [--keep DIR]

Each run is `simworld.generate.generate(scenario, out, workers=W, limit=N)` into a fresh
folder (--limit samples equal the full run's, so any subset is representative). Columns:
`towns+plan s` is the wait before the first sample is ready to render (worker start-up,
the first towns built, their files written and planned: what nothing overlaps);
`render+write s` is the rest, rendering and writing the samples (with two or more workers
the later towns are built alongside); `samples/s` is rendered samples per render+write
second, `end-to-end` per total second; `cores busy` is the CPU seconds of the driver and its
pool workers per wall second (process executor; near the core count: CPU-bound, where
overlapping stages cannot help, only less work).
Runs with different worker counts / executors must give one fingerprint (checked).

`vs render.py`: right after a scenario's runs, `benchmarks/render.py`'s full-res pair of that
scenario (vigor-like: `vigor-full`, a 1024x512 panorama and a 640² tile; kitti-like: `kitti`)
is timed with the same backend, shadows and worker count (`--pair-seconds`), so both rates see
the same machine load; `ratio` = samples/s (render + write, as `simworld generate` prints it;
`end-to-end` includes the towns) / pairs/s. Issue goals: vigor-like >= 0.3, kitti-like >= 0.5.
A vigor-like sample is a pair plus VIGOR's 3 semi-positive 640² tiles. The same pair is also
timed in the scenario's first town (`own-town`): render.py's town (`TownConfig()`, ~12k
triangles) is lighter than a scenario's, so that ratio says how far the samples are from what
rendering their own scenes costs, apart from the heavier scenes.

The loader part times `CrossViewDataset` (cross.data.loader) over the train split of each
scenario's dataset at a training resolution, from the PNG folders and from its HDF5 cache, with
0 and 2 DataLoader workers, using `throughput` from benchmarks/loader.py (which benchmarks
the loader at larger sizes on a synthetic dataset). With `--executors ...,ray` a local Ray
instance (one CPU per worker) is started once beforehand, so its start-up is not counted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the benchmarks/render.py pair each scenario's samples are compared with, and the goal
RENDER_PAIR = {"vigor-like": ("vigor-full", 0.3), "kitti-like": ("kitti", 0.5)}

# training resolutions for the loader part: (ground WxH, satellite px); None = as stored
LOADER_SIZES = {
    "tiny": (None, None),
    "kitti-like": ((616, 184), 256),
    "vigor-like": ((512, 256), 256),
}


def _bench(name: str):
    """benchmarks/<name>.py as a module (benchmarks/ is not a package). Imported by its plain
    name from benchmarks/ on sys.path, which spawned workers inherit, so they can unpickle its
    functions (render.py's workers)."""
    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    return importlib.import_module(name)


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (a process pool's
    workers, reaped when generate() closes it)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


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
    ap.add_argument("--pair-seconds", type=float, default=4.0,
                    help="seconds per benchmarks/render.py pair timing (0: skip it)")
    ap.add_argument("--keep", default=None, help="write the datasets here instead of a temp dir")
    args = ap.parse_args()
    limits = args.limits * len(args.scenarios) if len(args.limits) == 1 else args.limits
    if len(limits) != len(args.scenarios):
        ap.error("--limits: give one value or one per scenario")

    import torch

    from simworld.generate import generate
    from simworld.sampling import town_config, town_slots
    from simworld.scenario import load_scenario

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
    gen_rows, load_rows, stage_rows, pair_rows = [], [], [], []
    try:
        for scen, limit in zip(args.scenarios, limits):
            path = ROOT / "scenarios" / f"{scen}.yaml"
            prints, first = set(), None
            for executor in args.executors:
                for w in args.workers:
                    out = tmp / f"{scen}-{executor}-w{w}"
                    shutil.rmtree(out, ignore_errors=True)
                    cpu0 = _cpu_s()
                    doc = generate(path, out, workers=w, limit=limit, progress=False,
                                   executor=executor)
                    t = doc["_timing"]
                    total = t["towns_s"] + t["render_s"]
                    busy = (_cpu_s() - cpu0) / total if executor == "process" else float("nan")
                    gen_rows.append((scen, executor, w, t["rendered"], t["towns_s"], t["render_s"],
                                     t["rendered"] / t["render_s"], t["rendered"] / total, busy))
                    stage_rows.append((scen, executor, w, t["rendered"], t["stages"],
                                       t["rendered"] / t["render_s"]))
                    prints.add(doc["fingerprint"])
                    first = first or out
                    print("  " + _fmt_gen(gen_rows[-1]), flush=True)
            same = "same" if len(prints) == 1 else f"DIFFERENT ({len(prints)})"
            print(f"  {scen}: fingerprint across runs {same}", flush=True)
            if scen in RENDER_PAIR and args.pair_seconds > 0 and "process" in args.executors:
                pair, goal = RENDER_PAIR[scen]
                scenario = load_scenario(path)
                slot = town_slots(scenario)[0]
                own = (town_config(scenario, slot.index), slot.seed)
                for w in args.workers:
                    rate, own_rate = (_bench("render").run(scenario.render.backend, pair,
                                                           scenario.appearance.shadows, w,
                                                           args.pair_seconds, town)[0]
                                      for town in (None, own))
                    row = next(r for r in gen_rows if r[:3] == (scen, "process", w))
                    pair_rows.append((scen, w, row[6], row[7], pair, rate, goal, own_rate))
                    print("  " + _fmt_pair(pair_rows[-1]), flush=True)
            if args.no_loader:
                continue
            lb = _bench("loader")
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
    if pair_rows:
        print("\nvs benchmarks/render.py (its full-res pair, same backend, shadows and workers, "
              "timed right after the scenario's runs); ratio = samples/s / pairs/s; own-town: "
              "the same pair in the scenario's first town instead of render.py's TownConfig() "
              "town (what the GL work of this scenario's scenes costs)")
        print(_PAIR_HEAD)
        for r in pair_rows:
            print(_fmt_pair(r))
    if load_rows:
        print("\nloader (CrossViewDataset, train split, batch "
              f"{args.batch}; DataLoader workers 0 and 2)")
        print(_LOAD_HEAD)
        for r in load_rows:
            print(_fmt_load(r))


_GEN_HEAD = (f"{'scenario':<11} {'executor':<8} {'workers':>7} {'samples':>7} {'towns+plan s':>12} "
             f"{'render+write s':>14} {'samples/s':>9} {'end-to-end':>10} {'cores busy':>10}")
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


_PAIR_HEAD = (f"{'scenario':<11} {'workers':>7} {'samples/s':>9} {'end-to-end':>10} {'pair':<11} "
              f"{'pairs/s':>8} {'ratio':>6} {'e2e ratio':>9} {'goal':>5} {'':<6} "
              f"{'own-town pairs/s':>16} {'ratio':>6}")


def _fmt_pair(r) -> str:
    scen, w, sps, e2e, pair, rate, goal, own = r
    ok = "met" if sps / rate >= goal else "MISSED"
    return (f"{scen:<11} {w:>7} {sps:>9.2f} {e2e:>10.2f} {pair:<11} {rate:>8.2f} "
            f"{sps / rate:>6.2f} {e2e / rate:>9.2f} {goal:>5.2f} {ok:<6} {own:>16.2f} "
            f"{sps / own:>6.2f}")


def _fmt_gen(r) -> str:
    scen, ex, w, n, ts, tr, sps, e2e, busy = r
    return (f"{scen:<11} {ex:<8} {w:>7} {n:>7} {ts:>12.1f} {tr:>14.1f} {sps:>9.2f} "
            f"{e2e:>10.2f} {busy:>10.2f}")


def _fmt_load(r) -> str:
    scen, n, size, name, w, sps = r
    return f"{scen:<11} {n:>7} {size:<13} {name:<7} {w:>7} {sps:>9.1f}"


if __name__ == "__main__":
    main()
