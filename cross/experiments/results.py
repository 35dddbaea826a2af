"""Experiment summaries: results.md (mean ± std over seeds), error-CDF, learning-curve and knob
plots (PNG, Agg).

Input: the results.json document of cross/experiments/experiment.py; its rows are
`RunRecord`s (cross/experiments/record.py).

"Exceeds the spread": |difference of the two means| > the sum of the two standard deviations
(sample std over seeds, ddof 1; 0 with one seed, so then any difference exceeds it).
"""

from __future__ import annotations

import json
import re
from collections import OrderedDict
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from cross.evaluation.metrics import read_predictions
from cross.experiments.record import RunRecord, records_of
from cross.train.run_folder import VAL_LOG

COLUMNS = (("loc_mean_m", "loc mean m"), ("loc_median_m", "loc median m"),
           ("ori_mean_deg", "ori mean °"), ("ori_median_deg", "ori median °"),
           ("loc_recall.1", "R@1m"), ("loc_recall.3", "R@3m"), ("loc_recall.5", "R@5m"),
           ("ori_recall.1", "R@1°"), ("ori_recall.3", "R@3°"), ("ori_recall.5", "R@5°"),
           ("lateral_median_m", "lat med m"), ("longitudinal_median_m", "lon med m"),
           ("fps", "fps"), ("init_loc_median_m", "init loc med m"),
           ("centre_loc_median_m", "centre loc med m"))
KNOB_METRICS = (("loc_median_m", "median localization error (m)"),
                ("ori_median_deg", "median orientation error (°)"))


def _get(m: dict, key: str):
    for part in key.split("."):
        if m is None:
            return None
        m = m.get(part)
    return m


def _label(settings: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in settings.items()) or "default"


def row_label(r: RunRecord) -> str:
    return r.label or _label(r.settings)


def mean_std(values) -> tuple[float, float, int]:
    v = np.array([x for x in values if x is not None], float)
    if len(v) == 0:
        return float("nan"), float("nan"), 0
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0, len(v)


def exceeds(a: tuple[float, float, int], b: tuple[float, float, int]
            ) -> tuple[float, float, bool | None]:
    """(difference b - a of the means, spread = sum of the stds, whether |difference| > spread)
    for two (mean, std, n); the verdict is None when either has one seed (no spread)."""
    d, spread = b[0] - a[0], a[1] + b[1]
    return d, spread, bool(abs(d) > spread) if min(a[2], b[2]) > 1 else None


def _decimals(x: float) -> int:
    return 1 if abs(x) >= 100 else 2 if abs(x) >= 10 else 3


def _fmt(x: float, decimals: int | None = None) -> str:
    if x is None or not np.isfinite(x):
        return "n/a"
    return f"{x:.{_decimals(x) if decimals is None else decimals}f}"


def _cell(mu: float, sd: float, n: int, decimals: int | None = None) -> str:
    """'mean ± std (n)'; one seed has no std, no value is n/a."""
    if n == 0:
        return "n/a"
    dec = _decimals(mu) if decimals is None else decimals   # the std with the mean's decimals
    return f"{_fmt(mu, dec)} ({n})" if n == 1 else f"{_fmt(mu, dec)} ± {_fmt(sd, dec)} ({n})"


def grouped(rows: list[RunRecord]):
    """{(dataset, split, eval setting): {setting label: [per-seed setting metrics]}}"""
    out: "OrderedDict" = OrderedDict()
    for r in rows:
        for split, doc in r.metrics.items():
            for s in doc["by_setting"]:
                key = (r.dataset, split, s["setting"])
                out.setdefault(key, OrderedDict()).setdefault(row_label(r), []).append(s)
    return out


def grouped_analyses(rows: list[RunRecord]):
    """{(dataset, analysis, split): {setting label: {analysis row: {metric: [per seed]}}}}"""
    out: "OrderedDict" = OrderedDict()
    for r in rows:
        for name, per_split in r.analyses.items():
            for split, doc in per_split.items():
                by = out.setdefault((r.dataset, name, split), OrderedDict())
                by_row = by.setdefault(row_label(r), OrderedDict())
                for arow, metrics in (doc.get("rows") or {}).items():
                    cell = by_row.setdefault(arow, OrderedDict())
                    for k, v in metrics.items():
                        cell.setdefault(k, []).append(v)
    return out


def _heading(level: int, text: str) -> str:
    return "#" * min(level, 6) + " " + text


def _metric_tables(rows: list[RunRecord], level: int) -> list[str]:
    lines = []
    versions: dict[str, set] = {}   # label -> the search versions of its rows
    for r in rows:
        versions.setdefault(row_label(r), set()).add(r.search_version)
    for (ds, split, setting), by_label in grouped(rows).items():
        lines += [_heading(level, f"{ds} · {split} · {setting}"), ""]
        lines.append("| setting | " + " | ".join(c for _, c in COLUMNS) + " |")
        lines.append("|---" * (len(COLUMNS) + 1) + "|")
        stats = {}
        for label, ms in by_label.items():
            cells = []
            for key, _ in COLUMNS:
                stats[(label, key)] = mean_std(_get(m, key) for m in ms)
                cells.append(_cell(*stats[(label, key)], decimals=2))
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        labels = list(by_label)
        if len(labels) > 1:
            lines += ["", "Median localization error, pairwise: difference of means vs the "
                      "spread (sum of the two stds):", ""]
            for i, a in enumerate(labels):
                for b in labels[i + 1:]:
                    sa, sb = stats[(a, "loc_median_m")], stats[(b, "loc_median_m")]
                    if min(sa[2], sb[2]) == 0:
                        continue
                    d, spread, big = exceeds(sa, sb)
                    verdict = {True: "exceeds the spread", False: "within the spread",
                               None: "one seed, no spread to judge by"}[big]
                    if len(versions[a] | versions[b]) > 1:   # as claims' rule
                        verdict = "searched with different code, not comparable"
                    lines.append(f"- {b} − {a}: {d:+.2f} m (spread {spread:.2f} m): {verdict}")
        lines.append("")
    return lines


def _analysis_tables(rows: list[RunRecord], level: int) -> list[str]:
    lines = []
    notes = OrderedDict()
    for r in rows:
        for name, per_split in r.analyses.items():
            for split, doc in per_split.items():
                notes.setdefault((name, split), doc.get("notes") or "")
    for (ds, name, split), by_label in grouped_analyses(rows).items():
        metrics: list[str] = []
        for by_row in by_label.values():
            for cell in by_row.values():
                metrics += [k for k in cell if k not in metrics]
        lines += [_heading(level, f"analysis {name} · {ds} · {split}"), ""]
        if notes.get((name, split)):
            lines += [notes[(name, split)], ""]
        lines.append("| setting | row | " + " | ".join(metrics) + " |")
        lines.append("|---" * (len(metrics) + 2) + "|")
        stats = {}
        for label, by_row in by_label.items():
            for arow, cell in by_row.items():
                cells = []
                for k in metrics:
                    stats[(label, arow, k)] = mean_std(cell.get(k, []))
                    cells.append(_cell(*stats[(label, arow, k)]))
                lines.append(f"| {label} | {arow} | " + " | ".join(cells) + " |")
        pairs = []
        labels = list(by_label)
        arows = list(OrderedDict.fromkeys(a for br in by_label.values() for a in br))
        for arow in arows:                      # one analysis row across settings
            have = [l for l in labels if arow in by_label[l]]
            for i, a in enumerate(have):
                for b in have[i + 1:]:
                    pairs.append((f"{b} − {a}", arow, (a, arow), (b, arow)))
        for label in labels:                    # within a setting: each row vs the first
            rs = list(by_label[label])
            for arow in rs[1:]:
                pairs.append((label, f"{arow} − {rs[0]}", (label, rs[0]), (label, arow)))
        if pairs:
            lines += ["", "Differences of means (bold: exceeds the spread, the sum of the two "
                      "stds; never bold where a side has one seed):", "",
                      "| setting | row | " + " | ".join(metrics) + " |",
                      "|---" * (len(metrics) + 2) + "|"]
            for what, arow, ka, kb in pairs:
                cells = []
                for k in metrics:
                    a, b = stats.get((*ka, k)), stats.get((*kb, k))
                    if a is None or b is None or not (np.isfinite(a[0]) and np.isfinite(b[0])):
                        cells.append("n/a")
                        continue
                    d, _, big = exceeds(a, b)
                    txt = ("+" if d >= 0 else "−") + _fmt(abs(d))
                    cells.append(f"**{txt}**" if big else txt)
                lines.append(f"| {what} | {arow} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _hours(s: float) -> str:
    if s < 60:
        return f"{s:.1f} s"
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"


def results_markdown(doc: dict, *, level: int = 1,
                     figures: list[tuple[str, str]] | None = None) -> str:
    """The markdown of one results.json document; headings start at `level`; `figures`
    ((caption, link) pairs) are embedded at the end."""
    rows = records_of(doc)
    name = doc.get("experiment", "?")
    lines = [_heading(level, f"Experiment {name}"), "",
             f"{len(rows)} runs. Cells: mean ± std over seeds (n). Localization / orientation "
             "errors per SPEC section 5; recall = fraction strictly below the threshold; "
             "`init loc med` is the median error of the initial pose, `centre loc med` that "
             "of always answering the satellite tile's centre (the location prior of the "
             "tile placement; n/a for runs evaluated before it was recorded).", ""]
    if doc.get("command"):
        lines += [f"Reproduce: `{doc['command']}`"
                  + (f" (experiment file `{doc['experiment_file']}`)."
                     if doc.get("experiment_file") else "."), ""]
    if len(doc.get("parts") or []) > 1:   # summary.merge_parts: runs trained in several folders
        lines += ["Merged from parts: " + "; ".join(
            f"`{p['folder']}` ({len(p['runs'])} run{'s' if len(p['runs']) != 1 else ''}, "
            f"`{p['command']}`)" for p in doc["parts"])
            + ".", ""]
    versions = {r.search_version for r in rows}
    if len(versions) > 1:   # e.g. a part evaluated before the c2f kept inside the prior's box
        named = sorted(str(v) for v in versions if v is not None) + (
            ["unrecorded (rows written before they held it)"] if None in versions else [])
        lines += [f"Its rows were searched with different search code (SEARCH_VERSION "
                  f"{', '.join(named)}): "
                  "localization metrics compare only between rows of one version; analyses "
                  "that do not search (semantics, depth) compare across them.", ""]
    meta = []
    if doc.get("seeds") is not None:
        meta.append(f"seeds {', '.join(str(s) for s in doc['seeds'])}")
    if doc.get("splits"):
        meta.append(f"evaluated on {', '.join(doc['splits'])}"
                    + (f" ({doc['search']} search only)" if doc.get("search") else ""))
    if doc.get("analyses"):
        meta.append(f"analyses {', '.join(doc['analyses'])} on "
                    f"{', '.join(doc.get('analysis_splits') or [])}")
    if "n_planned" in doc:
        meta.append(f"{len(rows)} of {doc['n_planned']} planned runs"
                    + ("" if doc.get("complete") else " (INCOMPLETE)"))
    if doc.get("not_trained"):   # --no-train: a summary while the rest still trains
        meta.append(f"not trained yet and left out (--no-train): "
                    + ", ".join(f"`{n}`" for n in doc["not_trained"]))
    tot = {k: sum(getattr(r.time, k) for r in rows) for k in ("train_s", "eval_s", "analysis_s")}
    if any(tot.values()):
        meta.append(f"run time {_hours(sum(tot.values()))} in all (train "
                    f"{_hours(tot['train_s'])}, eval {_hours(tot['eval_s'])}, analyses "
                    f"{_hours(tot['analysis_s'])})")
    donors = sorted({str(Path(r.reused_from).parent.parent.parent)
                     for r in rows if r.reused_from})
    if donors:   # adopted runs trained elsewhere (cross/experiments/reuse.py): no train time here
        n = sum(bool(r.reused_from) for r in rows)
        meta.append(f"{n} run{'s' if n != 1 else ''} adopted, not retrained, from identical "
                    f"runs of {', '.join(f'`{d}`' for d in donors)} (their train time is "
                    "counted there)")
    if meta:
        text = "; ".join(meta)
        lines += [text[0].upper() + text[1:] + ".", ""]
    if doc.get("settings"):
        lines += [_heading(level + 1, "Settings"), "",
                  "| setting | overrides | x | runs | mean train | mean eval | mean analyses |",
                  "|---|---|---|---|---|---|---|"]
        for s in doc["settings"]:
            rs = [r for r in rows if r.setting == s["name"]]
            ov = ", ".join(f"`{k}: {v}`" for k, v in s["overrides"].items()) or "—"
            x = "" if s.get("x") is None else _fmt(s["x"])
            trained = [r for r in rs if not r.reused_from]
            mt = {k: mean_std(getattr(r.time, k)
                              for r in (trained if k == "train_s" else rs))[0]
                  for k in ("train_s", "eval_s", "analysis_s")}
            cells = [_hours(mt[k]) if np.isfinite(mt[k]) else "n/a"
                     for k in ("train_s", "eval_s", "analysis_s")]
            if len(trained) < len(rs):
                cells[0] = ("adopted" if not trained
                            else f"{cells[0]} ({len(rs) - len(trained)} adopted)")
            lines.append(f"| {s['label']} | {ov} | {x} | {len(rs)} | " + " | ".join(cells) + " |")
        lines.append("")
    if doc.get("datasets"):
        lines += [_heading(level + 1, "Datasets"), "",
                  "| dataset | source | limit | seed | scenario overrides | fingerprint |",
                  "|---|---|---|---|---|---|"]
        for d in doc["datasets"]:
            src = d.get("scenario") or d.get("path") or "?"
            ov = ", ".join(f"`{k}: {v}`" for k, v in (d.get("scenario_overrides") or {}).items())
            lim = "all" if d.get("limit") is None else d["limit"]
            seed = "scenario's" if d.get("seed") is None else d["seed"]
            lines.append(f"| {d['name']} | `{src}` | {lim} | {seed} | {ov or '—'} | "
                         f"`{d.get('fingerprint')}` |")
        lines.append("")
    lines += _metric_tables(rows, level + 1)
    lines += _analysis_tables(rows, level + 1)
    if figures:
        lines += [_heading(level + 1, "Figures"), ""]
        for caption, link in figures:
            lines += [f"![{caption}]({link})", ""]
    elif figures is None:
        lines += ["Figures: `plots/*.png` (error CDFs pooled over seeds"
                  + ("; median errors vs the knob" if doc.get("x_key") else "")
                  + ") and each run's `analysis/<name>-<split>/`.", ""]
    return "\n".join(lines)


def write_results_md(doc: dict, path: Path) -> None:
    Path(path).write_text(results_markdown(doc))


def save_figure(fig, path: Path) -> Path:
    """Write a finished figure to `path` and free it (every plot of this module)."""
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def cdf_plot(curves: "OrderedDict[str, np.ndarray]", title: str, xlabel: str, path: Path,
             xmax: float | None = None) -> None:
    matplotlib.use("Agg")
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
    save_figure(fig, path)


def prediction_errors(run_dir: Path, split: str, setting: str) -> tuple[list, list]:
    """(localization errors, initial-pose localization errors) of one run / split / setting."""
    p = Path(run_dir) / f"predictions-{split}.jsonl"
    if not p.is_file():
        return [], []
    recs = [r for r in read_predictions(p) if r["setting"] == setting]
    init = [float(np.hypot(r["init"]["x"] - r["true"]["x"], r["init"]["y"] - r["true"]["y"]))
            for r in recs]
    return [r["loc_err_m"] for r in recs], init


def write_plots(rows: list[RunRecord], folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (ds, split, setting), by_label in grouped(rows).items():
        curves: OrderedDict = OrderedDict()
        init_all = []
        for r in rows:
            if r.dataset != ds or split not in r.metrics:
                continue
            err, init = prediction_errors(Path(r.run_dir), split, setting)
            curves.setdefault(row_label(r), []).extend(err)
            if not init_all:
                init_all = init
        curves["initial pose"] = init_all
        path = folder / f"cdf-{ds}-{split}-{setting}.png"
        cdf_plot(curves, f"{ds} · {split} · {setting} (pooled over seeds)",
                 "localization error (m)", path)
        paths.append(path)
    paths += write_learning_curves(rows, folder)
    return paths


def validation_curve(run_dir: Path) -> tuple[list[int], list[float], str | None]:
    """(steps, validation median localization errors in m, validation setting) of one run,
    from its val_log.jsonl (a resumed run may log a step twice: the last entry wins)."""
    p = Path(run_dir) / VAL_LOG
    if not p.is_file():
        return [], [], None
    by_step, setting = {}, None
    for line in p.read_text().splitlines():
        if line.strip():
            rec = json.loads(line)
            by_step[int(rec["step"])] = float(rec["val_loc_median_m"])
            setting = rec.get("setting", setting)
    steps = sorted(by_step)
    return steps, [by_step[s] for s in steps], setting


def write_learning_curves(rows: list[RunRecord], folder: Path) -> list[Path]:
    """plots/learning-<dataset>.png: the validation median against the training step, one
    line per run (colour: its row label, marker: its seed); a run validated at fewer than two
    steps (e.g. val_every 0: only the final validation) has no curve."""
    matplotlib.use("Agg")
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ds in dict.fromkeys(r.dataset for r in rows):
        runs = [(r, *validation_curve(Path(r.run_dir))) for r in rows if r.dataset == ds]
        runs = [x for x in runs if len(x[1]) >= 2]
        if not runs:
            continue
        labels = list(dict.fromkeys(row_label(r) for r, *_ in runs))
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        fig, ax = plt.subplots(figsize=(6.5, 4.2), dpi=100)
        for r, steps, med, _ in runs:
            ax.plot(steps, med, marker="osD^v<>"[r.seed % 7], linewidth=1.2,
                    color=colours[labels.index(row_label(r)) % len(colours)],
                    label=f"{row_label(r)} · seed {r.seed}")
        settings = sorted({s for *_, s in runs if s})
        ax.set_yscale("log")
        ax.set_xlabel("training step")
        ax.set_ylabel("validation median localization error (m)")
        ax.grid(alpha=0.3, which="both")
        ax.set_title(f"{ds} · validation ({', '.join(settings) or 'recipe setting'}), per run",
                     fontsize=10)
        ax.legend(fontsize=7)
        paths.append(save_figure(fig, folder / f"learning-{ds}.png"))
    return paths


def knob_series(rows: list[RunRecord], metric: str):
    """{(dataset, split, eval setting, group): [(x, mean, std, n)] sorted by x} of one metric."""
    acc: "OrderedDict" = OrderedDict()
    for r in rows:
        if r.x is None:
            continue
        for split, doc in r.metrics.items():
            for s in doc["by_setting"]:
                key = (r.dataset, split, s["setting"], r.group or "all")
                acc.setdefault(key, OrderedDict()).setdefault(float(r.x), []).append(
                    _get(s, metric))
    return OrderedDict((k, [(x, *mean_std(v)) for x, v in sorted(by_x.items())])
                       for k, by_x in acc.items())


def knob_name(x_key: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "-", x_key.split(".")[-1])


def write_knob_plots(rows: list[RunRecord], folder: Path, x_key: str) -> list[Path]:
    """plots/<metric>-vs-<knob>.png: mean ± std over seeds vs the knob, one line per
    (dataset, split, eval setting, other settings)."""
    matplotlib.use("Agg")
    folder.mkdir(parents=True, exist_ok=True)
    knob, paths = knob_name(x_key), []
    for metric, ylabel in KNOB_METRICS:
        series = knob_series(rows, metric)
        if not series:
            continue
        fig, ax = plt.subplots(figsize=(6.5, 4.2), dpi=100)
        for (ds, split, setting, group), pts in series.items():
            xs = [p[0] for p in pts]
            ax.errorbar(xs, [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o",
                        capsize=3, label=" · ".join(
                            x for x in (ds if len({k[0] for k in series}) > 1 else "", split,
                                        setting, "" if group == "all" else group) if x))
        ax.set_xlabel(x_key)
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.set_title(f"{ylabel} vs {knob} (mean ± std over seeds)", fontsize=10)
        ax.legend(fontsize=7)
        paths.append(save_figure(fig, folder / f"{metric}-vs-{knob}.png"))
    return paths
