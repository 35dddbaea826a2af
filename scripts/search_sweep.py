"""Which search shape does a trained run need? Every variant on the same samples (docs/recipe.md).

Each batch is prepared once (features, nodes, depth) and then searched with every variant, so
the variants differ in the search alone: the exhaustive grid and c2f shapes given as
`NAME:KEY=VALUE,...` over the run's `eval.search` (keys of cross.config.SearchConfig; `search`,
`n_xy` and `n_yaw` are the setting's, e.g. `fine:search=exhaustive,n_xy=65,n_yaw=33`). One line
per variant: hypotheses scored per sample, median / mean error, lateral median, R@1m / R@5m,
and the share of samples whose exhaustive pose outscores the variant's (a basin the search
missed). Tune on val; read test once.

    python scripts/search_sweep.py RUN --data DATASET --split val --samples 150 \
        --orientation 10 --variant x25:c2f_coarse_xy=25 --variant k16:c2f_topk=16
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset

from cross.data.loader import collate
from cross.evaluation.config import EvalSetting, search_config
from cross.evaluation.metrics import pose_errors
from cross.evaluation.predict import eval_dataset, subset_indices
from cross.models.inference import localize, model_score_fn, search
from cross.train.augment import rotate_pose, sat_rot90
from cross.train.run_folder import load_run, run_data


def parse_variant(text: str) -> tuple[str, dict]:
    """'NAME:k=v,k=v' -> (NAME, {k: int or bool})."""
    name, _, body = text.partition(":")
    out = {}
    for item in filter(None, body.split(",")):
        k, _, v = item.partition("=")
        out[k] = {"true": True, "false": False}.get(v, v if k == "search" else None)
        if out[k] is None:
            out[k] = int(v)
    return name, out


def rot90_score_fn(model, batch):
    """Test-time averaging over the tile's four quarter turns (`augment.sat_rot90`: exact, the
    poses turned with it): score(poses) = mean over k of the model's score of the poses turned
    by k quarter turns against the tile turned by k. The panorama's yaw roll is exact too but
    the model is nearly roll-equivariant, so only the tile's turns average anything out."""
    B = batch.sat.shape[0]
    turns = [model_score_fn(model, model.prepare(sat_rot90(batch, torch.full((B,), k))))
             for k in range(4)]

    def score(poses: torch.Tensor) -> torch.Tensor:   # (B, K, 3) -> (B, K)
        K = poses.shape[1]
        centre = batch.sat_center.repeat_interleave(K, 0)
        total = 0.0
        for k, turned_score in enumerate(turns):
            turned = rotate_pose(poses.reshape(-1, 3), centre, torch.full((B * K,), k))
            total = total + turned_score(turned.view(B, K, 3))
        return total / 4
    return score


@torch.no_grad()
def sweep(run: Path, data: Path, split: str, samples: int, orientation: float,
          variants: list[tuple[str, dict]], checkpoint: str = "best",
          exhaustive: bool = True, rot90_tta: bool = False) -> list[dict]:
    cfg, model, _, device = load_run(run, checkpoint)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    setting = EvalSetting(orientation_noise_deg=orientation, translation_noise_m=20.0)
    base = cfg.eval.search
    shapes = {}
    if exhaustive:   # left out at +-180 deg, where the 69,696-pose grid is most of the cost
        shapes["exhaustive"] = search_config(base, setting.model_copy(update={"search": "exhaustive"}))
    shapes["c2f"] = search_config(base, setting)
    for name, keys in variants:   # 'search', 'n_xy', 'n_yaw' are the setting's (exhaustive grids)
        keys = dict(keys)
        own = {k: keys.pop(k) for k in ("search", "n_xy", "n_yaw") if k in keys}
        shapes[name] = search_config(base.model_copy(update=keys), setting.model_copy(update=own))
    tta = {"c2f-rot90": shapes["c2f"]} if rot90_tta else {}
    ds = eval_dataset(cfg.data, cfg.eval, data, split, setting, None)
    ds = Subset(ds, subset_indices(len(ds), min(samples, len(ds)), cfg.eval.subset))
    loader = DataLoader(ds, batch_size=cfg.eval.batch_size, collate_fn=collate)
    names = list(shapes) + list(tta)
    err = {n: [] for n in names}
    lat = {n: [] for n in names}
    score = {n: [] for n in names}
    counted = {n: 0 for n in names}   # hypotheses the search scored for one sample
    for batch in loader:
        batch = batch.to(device)
        prep = model.prepare(batch)
        true = batch.pose_true.double().cpu().numpy()
        tta_fn = rot90_score_fn(model, batch) if tta else None
        for n, scfg in list(shapes.items()) + list(tta.items()):
            res = (search(tta_fn, batch.pose_init, scfg) if n in tta
                   else localize(model, batch, scfg, prep=prep))
            counted[n] = int(res.hypotheses.shape[1])
            e = pose_errors(res.pose.double().cpu().numpy(), true)
            err[n] += list(e["loc_err_m"])
            lat[n] += list(np.abs(e["lateral_m"]))
            score[n] += list(res.score.double().cpu().numpy())
    ex = np.array(score["exhaustive"]) if exhaustive else None
    rows = []
    for n in names:
        e = np.array(err[n])
        rows.append({"variant": n, "hypotheses": counted[n], "n": len(e),
                     "median_m": float(np.median(e)), "mean_m": float(e.mean()),
                     "lateral_median_m": float(np.median(lat[n])),
                     "r1": float(np.mean(e <= 1)), "r5": float(np.mean(e <= 5)),
                     "missed": (float(np.mean(ex > np.array(score[n]) + 1e-6))
                                if ex is not None else None)})
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("--variant", action="append", default=[],
                   help="NAME:KEY=VALUE,... over the run's eval.search (repeatable)")
    p.add_argument("--data", type=Path, default=None)
    p.add_argument("--split", default="val")
    p.add_argument("--samples", type=int, default=150)
    p.add_argument("--orientation", type=float, default=10.0, help="+- degrees of yaw noise")
    p.add_argument("--checkpoint", choices=("best", "latest"), default="best")
    p.add_argument("--out", type=Path, default=None, help="append the rows as JSON lines here")
    p.add_argument("--no-exhaustive", action="store_true", help="leave the exhaustive grid out")
    p.add_argument("--rot90-tta", action="store_true",
                   help="also c2f on the score averaged over the tile's four quarter turns")
    a = p.parse_args()
    data = a.data or Path(run_data(a.run))
    rows = sweep(a.run, data, a.split, a.samples, a.orientation,
                 [parse_variant(v) for v in a.variant], a.checkpoint, not a.no_exhaustive,
                 a.rot90_tta)
    print(f"{a.run} on {data.name} {a.split}, +-{a.orientation:g} deg, {rows[0]['n']} samples")
    print("| variant | hypotheses | median m | mean m | lateral m | R@1m | R@5m | exhaustive outscores |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['hypotheses']} | {r['median_m']:.2f} | {r['mean_m']:.2f} | "
              f"{r['lateral_median_m']:.2f} | {r['r1']:.2f} | {r['r5']:.2f} | "
              f"{'n/a' if r['missed'] is None else format(r['missed'], '.2f')} |")
    if a.out:
        with open(a.out, "a") as f:
            for r in rows:
                f.write(json.dumps({"run": str(a.run), "data": str(data), "split": a.split,
                                    "orientation": a.orientation, **r}) + "\n")


if __name__ == "__main__":
    main()
