"""Training curves of several runs side by side: a train_log.jsonl figure and the validation
median against the step.

    python scripts/plot_runs.py RUN [RUN ...] [--labels a,b,...] [--key rank] [--smooth 25]
                                [--hline 2.197] --out curves.png

RUN is a run folder (`cross train --out`, or an experiment's runs/<dataset>/<run>). Left: the
`--key` figure of train_log.jsonl (e.g. `rank`, `node_sky`, `depth_ratio`), as means over
`--smooth` steps; right: val_log.jsonl's median localization error. A run folder without a
log is refused by name.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_log(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def smoothed(rows: list[dict], key: str, window: int) -> tuple[np.ndarray, np.ndarray]:
    """(step, mean of `key`) over consecutive windows of `window` logged steps."""
    pts = [(r["step"], r[key]) for r in rows if r.get(key) is not None]
    if not pts:
        return np.zeros(0), np.zeros(0)
    s, v = np.array(pts, float).T
    n = len(s) // window
    if n == 0:
        return s, v
    s, v = s[:n * window].reshape(n, window), v[:n * window].reshape(n, window)
    return s[:, -1], v.mean(1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--labels", default=None, help="comma-separated, one per run")
    ap.add_argument("--key", default="rank", help="train_log.jsonl figure to plot")
    ap.add_argument("--smooth", type=int, default=25, help="steps per mean")
    ap.add_argument("--hline", type=float, default=None, help="a reference level (e.g. chance)")
    ap.add_argument("--title", default=None)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    labels = a.labels.split(",") if a.labels else [r.name for r in a.runs]
    if len(labels) != len(a.runs):
        ap.error(f"--labels names {len(labels)} runs, {len(a.runs)} given")
    for r in a.runs:
        if not (r / "train_log.jsonl").is_file():
            ap.error(f"{r}: no train_log.jsonl (not a run folder)")
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    for run, label in zip(a.runs, labels):
        s, v = smoothed(read_log(run / "train_log.jsonl"), a.key, a.smooth)
        line, = ax0.plot(s, v, label=label, lw=1.2)
        val = run / "val_log.jsonl"
        if val.is_file():
            rows = read_log(val)
            ax1.plot([r["step"] for r in rows], [r["val_loc_median_m"] for r in rows], "o-",
                     color=line.get_color(), label=label, ms=3)
    if a.hline is not None:
        ax0.axhline(a.hline, color="k", ls=":", lw=0.8)
    ax0.set(xlabel="step", ylabel=f"{a.key} (mean of {a.smooth} steps)")
    ax1.set(xlabel="step", ylabel="validation median (m)")
    for ax in (ax0, ax1):
        ax.grid(alpha=0.3)
    ax0.legend(fontsize=8)
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
