"""The score's basin around the true pose, per trained run (docs/recipe.md, "Needle basins").

For the first N samples of a split: search them (+-180 deg, +-20 m, the run's c2f search), read
the score at the true pose, at the found pose and at the true pose moved by fixed offsets
(8 directions in x, y; +- in yaw). One JSON line per run: the median error, the share found
(<= 5 m), the share of misses whose true pose outscores the found one (the search missed a
basin the score has), the mean score change at each offset, and how the truth fares against the
run's own training grid (its fixed negatives) and against a dense grid of every pose 3 m or more
away (1 m x 5 deg over +-20 m x +-180 deg): a truth that beats the first and not the second is
a score trained only where the grid looks (docs/recipe.md, "A grid that moves"). With --plot,
the figure of docs/recipe/basins.png.

    python scripts/score_basin.py runs/a runs/b --split val --samples 32 --out basins.jsonl \
        --plot basins.png
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch
from torch.utils.data import Subset

from cross.data.loader import collate
from cross.evaluation.config import EvalSetting
from cross.evaluation.predict import eval_dataset, predict
from cross.models.hypotheses import grid_hypotheses
from cross.models.inference import model_score_fn
from cross.train.run_folder import load_run, run_data

XY_M = (0, 0.25, 0.5, 1, 1.5, 2, 3, 5, 10)
YAW_DEG = (0, 1, 2, 5, 10, 20, 45, 90)
FAR_M = 3.0   # "another place": at least this far from the truth


@torch.no_grad()
def basin(run: Path, split: str, n: int, which: str = "latest") -> dict:
    cfg, model, _, dev = load_run(run, which)
    setting = EvalSetting(orientation_noise_deg=180, translation_noise_m=20, search="c2f")
    ds = eval_dataset(cfg.data, cfg.eval, Path(run_data(run)), split, setting, None)
    n = min(n, len(ds))
    recs = predict(model, Subset(ds, range(n)), cfg.eval, setting, split, dev)
    batch = collate([ds[i] for i in range(n)]).to(dev)
    score = model_score_fn(model, model.prepare(batch))
    truth = batch.pose_true
    s_true = score(truth[:, None])[:, 0]
    found = torch.tensor([[r["pred"]["x"], r["pred"]["y"], r["pred"]["yaw_rad"]] for r in recs],
                         dtype=truth.dtype, device=dev)
    s_found = score(found[:, None])[:, 0]
    err = torch.tensor([r["loc_err_m"] for r in recs])
    miss = (err > 5).to(dev)

    def mean_change(offsets: torch.Tensor) -> float:     # offsets (M, 3)
        return float((score(truth[:, None] + offsets[None].to(dev, truth.dtype))
                      - s_true[:, None]).mean())

    def best_far(poses: torch.Tensor) -> torch.Tensor:   # best score of poses >= 3 m away
        far = (poses[..., :2] - truth[:, None, :2]).norm(dim=-1) >= FAR_M
        return score(poses).masked_fill(~far, -math.inf).max(1).values

    h = cfg.loss.hypotheses
    beats_grid = s_true > best_far(grid_hypotheses(truth, h.n_xy, h.n_yaw, h.max_xy_m,
                                                   h.max_yaw_rad))
    beats_dense = s_true > best_far(grid_hypotheses(truth, 41, 72, 20.0, math.pi))

    def share(x: torch.Tensor, m: torch.Tensor | None = None):
        x = x if m is None else x[m]
        return float(x.float().mean()) if x.numel() else None

    dirs = [2 * math.pi * k / 8 for k in range(8)]
    d_xy = [mean_change(torch.tensor([[r * math.cos(a), r * math.sin(a), 0.0] for a in dirs]))
            for r in XY_M]
    d_yaw = [mean_change(torch.tensor([[0.0, 0.0, math.radians(d)], [0.0, 0.0, -math.radians(d)]]))
             for d in YAW_DEG]
    return {"run": run.name, "split": split, "n": n, "checkpoint": which,
            "median_m": float(err.median()), "found": float((~miss).float().mean()),
            "truth_beats_found_on_misses":
                float((s_true > s_found)[miss].float().mean()) if miss.any() else None,
            "truth_beats_training_grid": share(beats_grid),
            "truth_beats_training_grid_on_misses": share(beats_grid, miss),
            "truth_beats_dense_far": share(beats_dense),
            "truth_beats_dense_far_on_misses": share(beats_dense, miss),
            "logit_scale": float(model.logit_scale()), "xy_m": list(XY_M), "d_score_xy": d_xy,
            "yaw_deg": list(YAW_DEG), "d_score_yaw": d_yaw}


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for r in rows:
        lab = f'{r["run"]}: {r["median_m"]:.1f} m'
        line, = ax[0].plot(r["xy_m"], r["d_score_xy"], marker=".", label=lab)
        ax[1].plot(r["yaw_deg"], r["d_score_yaw"], marker=".", color=line.get_color())
    for a, half_step, name in ((ax[0], 1.25, "translation offset from the truth (m)"),
                               (ax[1], 5.625, "yaw offset from the truth (deg)")):
        a.set_xscale("symlog", linthresh=1)
        a.set_xlim(left=0)
        a.axvline(half_step, color="0.6", lw=0.8)
        a.set_xlabel(name)
        a.grid(alpha=0.3)
    ax[0].set_ylabel("score(truth + offset) - score(truth)")
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Score basin around the true pose (grey: half the recipe's coarse search step)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--split", default="val")
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--checkpoint", choices=("latest", "best"), default="latest")
    ap.add_argument("--out", type=Path, help="append one JSON line per run")
    ap.add_argument("--plot", type=Path, help="write the figure (of --out's lines if given)")
    args = ap.parse_args()
    rows = []
    for run in args.runs:
        row = basin(run, args.split, args.samples, args.checkpoint)
        print(json.dumps(row))
        rows.append(row)
        if args.out:
            with args.out.open("a") as f:
                f.write(json.dumps(row) + "\n")
    if args.plot:
        if args.out:
            rows = [json.loads(line) for line in args.out.read_text().splitlines() if line]
        plot(rows, args.plot)


if __name__ == "__main__":
    main()
