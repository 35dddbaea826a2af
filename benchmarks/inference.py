"""CROSS inference: exhaustive grid vs coarse-to-fine, speed and error, on the CPU.

    python benchmarks/inference.py [--config scenarios/train/vigor-full.yaml] [--threads 2]
        [--pairs 2] [--dataset DIR] [--samples 48] [--orientations 180,0] [--no-error]
    python benchmarks/inference.py --config scenarios/train/kitti-full.yaml \
        --dataset data/kitti --orientations 10                # kitti-like's oracle at +-10 deg

Searches (the config's `eval.search`, +-20 m and each of `--orientations`, default the VIGOR
protocol's +-180 deg and 0 deg):
- `exhaustive`: the n_xy x n_xy x n_yaw grid;
- `c2f`: the shipped coarse-to-fine (coarse grid seeded at its best local maxima, then finer
  levels around each seed);
- `c2f-cells`: the same coarse-to-fine seeded at the best coarse *cells*, with the pre-recipe
  coarse grid (9 x 9 x 32, 3 seeds): what the efficiency table measured before the recipe.

Speed: the config's model (randomly initialised: speed does not depend on the weights) at its
training resolution (the ground camera of `--dataset`, else a panorama), batch 1, `--pairs`
random pairs: hypotheses per pair, hypotheses scored per second (search only), pairs per second
(prepare + search) and the peak resident memory of the process (each configuration runs in a
fresh spawned process).

Error: the ORACLE of tests/test_cross_rendered.py (one-hot true classes as embeddings,
reliability from the true classes, rendered depth, the model's own node selection, alignment
and matching) on the first `--samples` test_same samples of `--dataset` (default a vigor-like
dataset generated into a temporary folder with `--limit 240`) at the config's
training resolution, initial poses as the evaluation draws them (noise seed 0). It isolates
the search: every miss is a search failure or an ambiguity of the exact score, not the model.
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
CELLS = dict(c2f_coarse_xy=9, c2f_coarse_yaw=32, c2f_topk=3, c2f_peaks=False)


def _maxrss_mb() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _search_cfg(config: Path, name: str, ori: float):
    from cross.evaluation.config import EvalSetting, search_config
    from cross.train.config import load_train_config
    cfg = load_train_config(config)
    base = cfg.eval.search
    if name == "c2f-cells":
        base = base.model_copy(update=CELLS)
    setting = EvalSetting(orientation_noise_deg=ori, translation_noise_m=20.0,
                          search="exhaustive" if name == "exhaustive" else "c2f")
    return cfg, search_config(base, setting)


def _test_same(config_data, dataset: Path, ori: float):
    """`dataset`'s test_same split at the config's resolution, initial poses as evaluated."""
    from cross.data.derive import NoiseSetting
    from cross.data.loader import CrossViewDataset
    return CrossViewDataset(dataset, "test_same", ground_size=tuple(config_data.ground_size),
                            sat_size=config_data.sat_size, experiment_seed=0,
                            noise=NoiseSetting(translation_m=20.0, orientation_deg=ori))


def _job_speed(args) -> dict:
    config, dataset, name, ori, pairs, threads = args
    import torch
    torch.set_num_threads(threads)
    from simworld.geometry import EquirectCamera

    from cross.data.batch import Batch
    from cross.data.loader import collate
    from cross.models.cross_model import CrossModel
    from cross.models.inference import model_score_fn, search
    cfg, scfg = _search_cfg(config, name, ori)
    torch.manual_seed(0)
    model = CrossModel(cfg.model).eval()
    W, H = cfg.data.ground_size
    S = cfg.data.sat_size
    # The ground camera of --dataset (a pinhole for kitti-like), else a panorama of the size.
    real = collate([_test_same(cfg.data, dataset, ori)[0]]) if dataset is not None else None
    camera = real.ground_camera if real is not None else EquirectCamera(W, H)
    cam_height = real.cam_height if real is not None else torch.tensor([2.5])

    def batch(seed):
        g = torch.Generator().manual_seed(seed)
        centre = torch.randn(1, 2, generator=g) * 50
        return Batch(ground=torch.rand(1, 3, H, W, generator=g), ground_camera=camera,
                    cam_height=cam_height, sat=torch.rand(1, 3, S, S, generator=g),
                    sat_center=centre, sat_mpp=torch.tensor([72.0 / S]),
                    pose_init=torch.cat([centre, torch.zeros(1, 1)], 1))

    t_search = t_total = 0.0
    n_hyp = 0
    with torch.no_grad():
        model.prepare(batch(99))                                          # warm-up
        for i in range(pairs):
            b = batch(i)
            t0 = time.perf_counter()
            prep = model.prepare(b)
            t1 = time.perf_counter()
            r = search(model_score_fn(model, prep, scfg.chunk_size), b.pose_init, scfg)
            t2 = time.perf_counter()
            t_search += t2 - t1
            t_total += t2 - t0
            n_hyp += r.scores.shape[1]
    return dict(name=name, ori=ori, hyps=n_hyp // pairs, hyp_s=n_hyp / t_search,
                pair_s=pairs / t_total, rss=_maxrss_mb())


def _job_error(args) -> dict:
    config, dataset, name, ori, samples, threads = args
    import numpy as np
    import torch
    torch.set_num_threads(threads)
    sys.path.insert(0, str(ROOT / "tests"))
    from test_cross_rendered import oracle_score_fn

    from cross.data.loader import collate
    from cross.evaluation.metrics import pose_errors
    from cross.models.inference import search
    cfg, scfg = _search_cfg(config, name, ori)
    ds = _test_same(cfg.data, dataset, ori)
    preds, trues, n_hyp = [], [], 0
    for i in range(min(samples, len(ds))):
        it = collate([ds[i]])
        fn = oracle_score_fn(it, torch.Generator().manual_seed(i))
        with torch.no_grad():
            r = search(fn, it.pose_init, scfg)
        preds.append(r.pose.double().numpy())
        trues.append(it.pose_true.double().numpy())
        n_hyp = r.scores.shape[1]
    e = pose_errors(np.concatenate(preds), np.concatenate(trues))
    return dict(name=name, ori=ori, n=len(preds), hyps=n_hyp,
                med=float(np.median(e["loc_err_m"])), mean=float(np.mean(e["loc_err_m"])),
                r1=float(np.mean(e["loc_err_m"] < 1.0)),
                ori_med=float(np.median(e["ori_err_deg"])))


def _run(fn, args):
    with mp.get_context("spawn").Pool(1) as pool:
        return pool.apply(fn, (args,))


SEARCHES = ("exhaustive", "c2f", "c2f-cells")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", type=Path, default=ROOT / "scenarios/train/vigor-full.yaml")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--dataset", type=Path, default=None,
                    help="dataset folder (default: a 240-sample vigor-like one)")
    ap.add_argument("--orientations", default="180,0",
                    help="orientation noise of each row, deg (kitti-like: 10,180)")
    ap.add_argument("--samples", type=int, default=48, help="oracle error: test_same samples")
    ap.add_argument("--no-error", action="store_true", help="skip the oracle error measurement")
    a = ap.parse_args()
    try:
        oris = [float(o) for o in a.orientations.split(",")]
    except ValueError:
        ap.error(f"--orientations {a.orientations!r}: expected comma-separated degrees, e.g. 180,0")
    cases = [(n, o) for o in oris for n in SEARCHES]
    from cross.train.config import load_train_config
    W, H = load_train_config(a.config).data.ground_size
    if a.dataset is None and W != 2 * H:
        ap.error(f"{a.config} trains at {W}x{H}, not a 2:1 panorama: give --dataset of its "
                 f"scenario (its ground camera is used)")

    import torch
    print(f"torch {torch.__version__}, CPU, {a.threads} threads, config {a.config.name}, "
          f"batch 1, {a.pairs} pairs per row")
    rows = [_run(_job_speed, (a.config, a.dataset, n, o, a.pairs, a.threads)) for n, o in cases]
    print(f"\n{'orientation':<13}{'search':<12}{'hyps/pair':>10}{'hyps/s':>11}{'pairs/s':>10}"
          f"{'peak RSS MB':>13}{'fewer hyps':>12}")
    for r in rows:
        ex = next(x for x in rows if x["ori"] == r["ori"] and x["name"] == "exhaustive")
        print(f"{r['ori']:<13g}{r['name']:<12}{r['hyps']:>10}{r['hyp_s']:>11.0f}"
              f"{r['pair_s']:>10.3f}{r['rss']:>13.0f}{ex['hyps'] / r['hyps']:>11.1f}x")
    if a.no_error:
        return
    with tempfile.TemporaryDirectory() as tmp:
        ds = a.dataset
        if ds is None:
            from simworld.generate import generate
            ds = Path(tmp) / "vigor"
            generate(ROOT / "scenarios" / "vigor-like.yaml", ds, workers=a.threads, limit=240,
                     progress=False)
        errs = [_run(_job_error, (a.config, ds, n, o, a.samples, a.threads)) for n, o in cases]
    print(f"\noracle (one-hot true classes, class reliability, true depth, 256 nodes) on "
          f"{errs[0]['n']} test_same samples of {ds}, init within +-20 m:")
    print(f"{'orientation':<13}{'search':<12}{'hyps':>7}{'median m':>10}{'mean m':>8}{'R@1m':>6}"
          f"{'ori med deg':>13}{'median vs exhaustive':>22}")
    for e in errs:
        ex = next(x for x in errs if x["ori"] == e["ori"] and x["name"] == "exhaustive")
        rel = 100 * (e["med"] / ex["med"] - 1) if ex["med"] > 0 else math.nan
        print(f"{e['ori']:<13g}{e['name']:<12}{e['hyps']:>7}{e['med']:>10.2f}{e['mean']:>8.2f}"
              f"{e['r1']:>6.2f}{e['ori_med']:>13.2f}{rel:>+21.0f}%")


if __name__ == "__main__":
    main()
