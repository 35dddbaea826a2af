"""CROSS inference speed: exhaustive grid vs coarse-to-fine, two resolutions, CPU.

    python benchmarks/inference.py [--threads 2] [--pairs 2] [--dataset DIR] [--no-error]

Speed: the default model (`ModelConfig()`: cnn backbone, N = 256 nodes, C = 64, randomly
initialised; speed does not depend on the weights) localizes `--pairs` random ground /
satellite pairs at ground 256x128 / sat 128 and ground 512x256 / sat 256 (equirect), with the
default `SearchConfig` (exhaustive: 33 x 33 x 129 = 140481 hypotheses over +-20 m, +-180 deg;
c2f: 9 x 9 x 33 coarse, 2 levels of 5 x 5 x 5 around the top 3). Reported: hypotheses scored
per second (search only, after `prepare`), pairs per second (prepare + search, end to end)
(speed-up: end to end; search speed-up: search only) and the peak resident memory of the process that ran the configuration (each configuration
runs in a fresh spawned process, so the peak is its own; torch's allocator is invisible to
tracemalloc, hence ru_maxrss). The idle baseline (torch imported, model built) is printed too.

Error: the ORACLE model of tests/test_cross_rendered.py (one-hot true classes as embeddings,
reliability from the true classes, rendered depth, the model's own node selection, alignment
and matching) on every sample of the rendered tiny dataset (generated into a temporary folder
unless --dataset is given), initial pose = truth + a fixed random offset within +-10 m,
+-30 deg, the same default search configurations. Median position / yaw error of both.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESOLUTIONS = ((256, 128, 128), (512, 256, 256))


def _maxrss_mb() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _setup(threads: int):
    import torch
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    return torch


def _batch(torch, W, H, S, seed):
    g = torch.Generator().manual_seed(seed)
    centre = torch.randn(1, 2, generator=g) * 50
    pose = torch.cat([centre + torch.randn(1, 2, generator=g) * 5,
                      (torch.rand(1, 1, generator=g) - 0.5) * 6], 1)
    return dict(ground=torch.rand(1, 3, H, W, generator=g), ground_model="equirect",
                cam_height=torch.tensor([2.5]), sat=torch.rand(1, 3, S, S, generator=g),
                sat_center=centre, sat_mpp=torch.tensor([51.2 / S]), pose_init=pose)


def _job_idle(threads: int) -> float:
    _setup(threads)
    from cross.config import ModelConfig
    from cross.models.cross_model import CrossModel
    CrossModel(ModelConfig()).eval()
    return _maxrss_mb()


def _job_speed(args) -> dict:
    W, H, S, search, pairs, threads = args
    torch = _setup(threads)
    from cross.config import ModelConfig, SearchConfig
    from cross.inference import model_score_fn, search_c2f, search_exhaustive
    from cross.models.cross_model import CrossModel
    model = CrossModel(ModelConfig()).eval()
    cfg = SearchConfig(search=search)
    t_search = t_total = 0.0
    n_hyp = 0
    with torch.no_grad():
        model.prepare(_batch(torch, W, H, S, 99))                       # warm-up
        for i in range(pairs):
            b = _batch(torch, W, H, S, i)
            t0 = time.perf_counter()
            prep = model.prepare(b)
            t1 = time.perf_counter()
            fn = model_score_fn(model, prep, cfg.chunk_size)
            if search == "exhaustive":
                r = search_exhaustive(fn, b["pose_init"], cfg.n_xy, cfg.n_yaw, cfg.max_xy_m,
                                      cfg.max_yaw_rad)
            else:
                r = search_c2f(fn, b["pose_init"], cfg.max_xy_m, cfg.max_yaw_rad,
                               cfg.c2f_coarse_xy, cfg.c2f_coarse_yaw, cfg.c2f_fine_xy,
                               cfg.c2f_fine_yaw, cfg.c2f_levels, cfg.c2f_topk)
            t2 = time.perf_counter()
            t_search += t2 - t1
            t_total += t2 - t0
            n_hyp += r.scores.shape[1]
    return dict(res=f"{W}x{H}/{S}", search=search, hyps=n_hyp // pairs,
                hyp_s=n_hyp / t_search, pair_s=pairs / t_total, s_pair=t_total / pairs,
                rss=_maxrss_mb())


def _job_error(args) -> dict:
    dataset, search, threads = args
    torch = _setup(threads)
    sys.path.insert(0, str(ROOT / "tests"))
    from test_cross_rendered import oracle_score_fn

    from cross.config import SearchConfig
    from cross.inference import search_c2f, search_exhaustive
    from simworld.dataset.loader import CrossViewDataset, collate
    from simworld.geometry import angle_error_deg
    cfg = SearchConfig(search=search)
    xy, yaw = [], []
    gen = torch.Generator().manual_seed(7)
    for split in ("train", "val", "test_same", "test_cross"):
        ds = CrossViewDataset(dataset, split)
        for i in range(len(ds)):
            it = collate([ds[i]])
            fn = oracle_score_fn(it, torch.Generator().manual_seed(i))
            off = (torch.rand(1, 3, generator=gen) * 2 - 1) * torch.tensor([10.0, 10.0,
                                                                            math.radians(30)])
            init = it["pose_true"] + off
            with torch.no_grad():
                if search == "exhaustive":
                    r = search_exhaustive(fn, init, cfg.n_xy, cfg.n_yaw, cfg.max_xy_m,
                                          cfg.max_yaw_rad)
                else:
                    r = search_c2f(fn, init, cfg.max_xy_m, cfg.max_yaw_rad, cfg.c2f_coarse_xy,
                                   cfg.c2f_coarse_yaw, cfg.c2f_fine_xy, cfg.c2f_fine_yaw,
                                   cfg.c2f_levels, cfg.c2f_topk)
            d = (r.pose - it["pose_true"])[0]
            xy.append(d[:2].norm().item())
            yaw.append(float(angle_error_deg(math.degrees(r.pose[0, 2].item()),
                                             math.degrees(it["pose_true"][0, 2].item()))))
    xy.sort()
    yaw.sort()
    med = lambda v: 0.5 * (v[(len(v) - 1) // 2] + v[len(v) // 2])
    return dict(search=search, n=len(xy), xy_med=med(xy), yaw_med=med(yaw),
                xy_max=max(xy), yaw_max=max(yaw))


def _run(fn, args):
    with mp.get_context("spawn").Pool(1) as pool:
        return pool.apply(fn, (args,))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--dataset", type=Path, default=None, help="rendered tiny dataset folder")
    ap.add_argument("--no-error", action="store_true", help="skip the oracle error measurement")
    a = ap.parse_args()

    import torch
    print(f"torch {torch.__version__}, CPU, {a.threads} threads, model: ModelConfig() (cnn, "
          f"N=256, C=64), equirect ground, batch 1, {a.pairs} pairs per row")
    with mp.get_context("spawn").Pool(1) as pool:
        idle = pool.apply(_job_idle, (a.threads,))
    rows = [_run(_job_speed, (W, H, S, s, a.pairs, a.threads))
            for W, H, S in RESOLUTIONS for s in ("exhaustive", "c2f")]
    print(f"\nidle process (torch + model): {idle:.0f} MB max RSS\n")
    print(f"{'ground/sat':<13}{'search':<12}{'hyps/pair':>10}{'hyps/s':>11}{'pairs/s':>10}"
          f"{'s/pair':>9}{'peak RSS MB':>13}{'speed-up':>10}{'search speed-up':>17}")
    for r in rows:
        ex = next(x for x in rows if x["res"] == r["res"] and x["search"] == "exhaustive")
        print(f"{r['res']:<13}{r['search']:<12}{r['hyps']:>10}{r['hyp_s']:>11.0f}"
              f"{r['pair_s']:>10.3f}{r['s_pair']:>9.2f}{r['rss']:>13.0f}"
              f"{ex['s_pair'] / r['s_pair']:>9.1f}x"
              f"{(ex['hyps'] / ex['hyp_s']) / (r['hyps'] / r['hyp_s']):>16.1f}x")
    if a.no_error:
        return
    with tempfile.TemporaryDirectory() as tmp:
        ds = a.dataset
        if ds is None:
            from simworld.generate import generate
            ds = Path(tmp) / "tiny"
            generate(ROOT / "scenarios" / "tiny.yaml", ds, workers=1, progress=False)
        errs = [_run(_job_error, (ds, s, a.threads)) for s in ("exhaustive", "c2f")]
    print(f"\noracle model (one-hot true classes, class reliability, true depth) on the rendered "
          f"tiny dataset, {errs[0]['n']} samples, init = truth + U(+-10 m, +-30 deg):")
    print(f"{'search':<12}{'median xy m':>12}{'median yaw deg':>16}{'max xy m':>10}"
          f"{'max yaw deg':>13}")
    for e in errs:
        print(f"{e['search']:<12}{e['xy_med']:>12.3f}{e['yaw_med']:>16.2f}{e['xy_max']:>10.2f}"
              f"{e['yaw_max']:>13.2f}")


if __name__ == "__main__":
    main()
