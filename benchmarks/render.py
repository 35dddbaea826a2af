"""Render throughput: pairs/s per backend, resolution and shadow setting, using all cores.

A pair is what one dataset sample needs: a ground view and a satellite tile, each with RGB,
depth/height, semantic and instance images, with appearances sampled per view.

    python benchmarks/render.py [--workers 2] [--seconds 4] [--backends mujoco,pyrender]

Uses a town from simworld.town.build.build_town when available, else the synthetic test scene
(said so in the output). Each worker process builds its own renderer; throughput is the sum.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import sys
import time

import numpy as np

PAIRS = {
    # name: (ground model, ground size, ortho size, ortho mpp)
    "vigor-train": ("equirect", (512, 256), 256, 0.5),
    "vigor-full": ("equirect", (1024, 512), 640, 0.2),
    "kitti": ("pinhole", (1240, 376), 512, 0.2),
}


def _scene(town=None):
    """(scene, ground height, description) of `build_town(TownConfig(), 0)`, or of
    `build_town(*town)` for a (TownConfig, seed) pair (a scenario's own town)."""
    from simworld.town.build import build_town
    from simworld.town.config import TownConfig
    config, seed = town if town is not None else (TownConfig(), 0)
    built = build_town(config, seed)
    what = "build_town(TownConfig(), seed=0)" if town is None else \
        f"build_town({config.style} town of {config.size_m:g} m, seed={seed})"
    return built.scene, built.ground_height, what


def _worker(args):
    backend, pair, shadows, seconds, seed, q, town = args
    import simworld.render as R
    R.gl.one_raster_thread()   # as simworld generate's workers do
    from simworld.geometry import OrthoCamera, ground_camera_from_fov, ground_T_world_cam
    from simworld.render import AppearanceConfig, make_renderer, sample_appearance
    scene, ground_h, _ = _scene(town)
    model, (w, h), osz, mpp = PAIRS[pair]
    gcam = ground_camera_from_fov(model, w, h, 81.0)
    cfg = AppearanceConfig(shadows=shadows)
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = scene.bounds
    r = make_renderer(scene, backend)

    def one():
        x, y = rng.uniform(x0 + 20, x1 - 20), rng.uniform(y0 + 20, y1 - 20)
        T = ground_T_world_cam(x, y, float(ground_h(x, y)) + 1.6, rng.uniform(-np.pi, np.pi))
        ga, sa = sample_appearance(cfg, "ground", rng), sample_appearance(cfg, "satellite", rng)
        g = r.render_ground(gcam, T, ga)
        s = r.render_ortho(OrthoCamera(osz, mpp, (x, y)), sa)
        return g, s

    one()
    one()  # warm up (shader compiles, cube tables)
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds or n < 2:
        one()
        n += 1
    dt = time.perf_counter() - t0
    cpu = (time.process_time() - c0) / n      # CPU seconds per pair (GL included: llvmpipe)
    stats = r.stats()
    r.close()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB (Linux: KiB)
    q.put((n, dt, peak, stats, R.PLATFORM.name + "/" + R.PLATFORM.device, cpu))


def run(backend, pair, shadows, workers, seconds, town=None):
    """(pairs/s, peak MiB per worker, renderer stats, GL platform, CPU s per pair) of
    `workers` processes rendering `pair` for `seconds`, in `build_town(TownConfig(), 0)` or in
    `town` = (TownConfig, seed)."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    ps = [ctx.Process(target=_worker, args=((backend, pair, shadows, seconds, 100 + k, q, town),))
          for k in range(workers)]
    for p in ps:
        p.start()
    res = [q.get() for _ in ps]
    for p in ps:
        p.join()
    rate = sum(n / dt for n, dt, *_ in res)
    cpu = float(np.mean([r[5] for r in res]))
    return rate, max(r[2] for r in res), res[0][3], res[0][4], cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--backends", default="mujoco,pyrender")
    ap.add_argument("--pairs", default=",".join(PAIRS))
    ap.add_argument("--shadows", default="off,on")
    a = ap.parse_args(argv)
    _, _, source = _scene()
    print(f"scene: {source}; workers: {a.workers}")
    rows = []
    for backend in a.backends.split(","):
        for pair in a.pairs.split(","):
            for sh in a.shadows.split(","):
                secs = a.seconds if backend == "mujoco" else max(a.seconds, 6.0)
                load0 = os.getloadavg()[0]
                rate, peak, stats, plat, cpu = run(backend, pair, sh == "on", a.workers, secs)
                load = max(load0, os.getloadavg()[0])
                rows.append((backend, pair, sh, rate, peak, stats, plat, cpu, load))
                print(f"  {backend:9s} {pair:12s} shadows={sh:3s} {rate:7.2f} pairs/s  "
                      f"{cpu * 1000:6.0f} ms CPU/pair  peak {peak:6.0f} MiB/worker  "
                      f"load {load:.1f}", flush=True)
    g, s = {"vigor-train": ("equirect 512x256", "256²"), "vigor-full": ("equirect 1024x512", "640²"),
            "kitti": ("pinhole 1240x376", "512²")}, None
    st = rows[0][5]
    print(f"\nscene objects {st.get('objects')}, triangles {st.get('triangles')}; GL {rows[0][6]}")
    print(f"pairs/s: measured wall-clock throughput of {a.workers} workers; CPU ms/pair: per "
          f"worker (GL included); ideal = {a.workers} cores / CPU time, i.e. what an otherwise "
          "idle machine gives if the workers scale; load: 1-min load average around the run "
          "(> workers means other processes shared the cores)")
    print("| backend | pair | ground | satellite | shadows | pairs/s | CPU ms/pair | ideal pairs/s | peak MiB/worker | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for backend, pair, sh, rate, peak, _, _, cpu, load in rows:
        print(f"| {backend} | {pair} | {g[pair][0]} | {g[pair][1]} | {sh} | {rate:.1f} | "
              f"{cpu * 1000:.0f} | {a.workers / cpu:.1f} | {peak:.0f} | {load:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
