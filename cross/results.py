"""Experiment summaries: results.md (mean ± std over seeds) and error-CDF plots (PNG, Agg).

Rows are results.json rows: {name, dataset, settings, seed, dataset_fingerprint, run_dir,
metrics: {split: metrics-SPLIT.json document}}.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from .evaluation.metrics import read_predictions

COLUMNS = (("loc_mean_m", "loc mean m"), ("loc_median_m", "loc median m"),
           ("ori_mean_deg", "ori mean °"), ("ori_median_deg", "ori median °"),
           ("loc_recall.1", "R@1m"), ("loc_recall.3", "R@3m"), ("loc_recall.5", "R@5m"),
           ("ori_recall.1", "R@1°"), ("ori_recall.3", "R@3°"), ("ori_recall.5", "R@5°"),
           ("lateral_median_m", "lat med m"), ("longitudinal_median_m", "lon med m"),
           ("fps", "fps"), ("init_loc_median_m", "init loc med m"))


def _get(m: dict, key: str):
    for part in key.split("."):
        if m is None:
            return None
        m = m.get(part)
    return m


def _label(settings: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in settings.items()) or "default"


def mean_std(values) -> tuple[float, float, int]:
    v = np.array([x for x in values if x is not None], float)
    if len(v) == 0:
        return float("nan"), float("nan"), 0
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0, len(v)


def grouped(rows: list[dict]):
    """{(dataset, split, eval setting): {grid label: [per-seed setting metrics]}}"""
    out: "OrderedDict" = OrderedDict()
    for r in rows:
        for split, doc in r["metrics"].items():
            for s in doc["by_setting"]:
                key = (r["dataset"], split, s["setting"])
                out.setdefault(key, OrderedDict()).setdefault(_label(r["settings"]), []).append(s)
    return out


def write_results_md(name: str, rows: list[dict], path: Path) -> None:
    lines = [f"# Experiment {name}", "",
             f"{len(rows)} runs. Cells: mean ± std over seeds (n). Localization / orientation "
             "errors per SPEC section 5; recall = fraction strictly below the threshold; "
             "`init loc med` is the median error of the initial pose.", ""]
    for (ds, split, setting), by_label in grouped(rows).items():
        lines += [f"## {ds} · {split} · {setting}", ""]
        lines.append("| setting | " + " | ".join(c for _, c in COLUMNS) + " |")
        lines.append("|---" * (len(COLUMNS) + 1) + "|")
        stats = {}
        for label, ms in by_label.items():
            cells = []
            for key, _ in COLUMNS:
                mu, sd, n = mean_std(_get(m, key) for m in ms)
                cells.append(f"{mu:.2f} ± {sd:.2f} ({n})")
                stats[(label, key)] = (mu, sd)
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        labels = list(by_label)
        if len(labels) > 1:
            lines += ["", "Median localization error, pairwise: difference of means vs the "
                      "spread (sum of the two stds):", ""]
            for i, a in enumerate(labels):
                for b in labels[i + 1:]:
                    (ma, sa), (mb, sb) = stats[(a, "loc_median_m")], stats[(b, "loc_median_m")]
                    d, spread = mb - ma, sa + sb
                    verdict = "exceeds the spread" if abs(d) > spread else "within the spread"
                    lines.append(f"- {b} − {a}: {d:+.2f} m (spread {spread:.2f} m): {verdict}")
        lines.append("")
    path.write_text("\n".join(lines))


def cdf_plot(curves: "OrderedDict[str, np.ndarray]", title: str, xlabel: str, path: Path,
             xmax: float | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    for label, err in curves.items():
        e = np.sort(np.asarray(err, float))
        if len(e) == 0:
            continue
        init = label.startswith("initial")
        ax.step(np.concatenate([[0.0], e]), np.arange(len(e) + 1) / len(e), where="post",
                label=f"{label} (n={len(e)})", linestyle="--" if init else "-",
                color="grey" if init else None)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of samples below")
    ax.set_ylim(0, 1)
    if xmax:
        ax.set_xlim(0, xmax)
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def prediction_errors(run_dir: Path, split: str, setting: str) -> tuple[list, list]:
    """(localization errors, initial-pose localization errors) of one run / split / setting."""
    p = Path(run_dir) / f"predictions-{split}.jsonl"
    if not p.is_file():
        return [], []
    recs = [r for r in read_predictions(p) if r["setting"] == setting]
    init = [float(np.hypot(r["init"]["x"] - r["true"]["x"], r["init"]["y"] - r["true"]["y"]))
            for r in recs]
    return [r["loc_err_m"] for r in recs], init


def write_plots(rows: list[dict], folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (ds, split, setting), by_label in grouped(rows).items():
        curves: OrderedDict = OrderedDict()
        init_all = []
        for r in rows:
            if r["dataset"] != ds or split not in r["metrics"]:
                continue
            err, init = prediction_errors(Path(r["run_dir"]), split, setting)
            curves.setdefault(_label(r["settings"]), []).extend(err)
            if not init_all:
                init_all = init
        curves["initial pose"] = init_all
        path = folder / f"cdf-{ds}-{split}-{setting}.png"
        cdf_plot(curves, f"{ds} · {split} · {setting} (pooled over seeds)",
                 "localization error (m)", path)
        paths.append(path)
    return paths
