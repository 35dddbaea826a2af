"""`cross summarize EXP_DIR [EXP_DIR ...] --out docs/results.md`: one document from experiments.

For every finished experiment folder (cross experiment's DIR: results.json with every planned
run) the document holds its results.md content (cross/experiments/results.py: settings, seeds, dataset
fingerprints, run times, metric and analysis tables, the reproducing command) with headings one
level down, and its figures: DIR/plots/*.png and the analysis figures of each setting's first
seed, copied to <out folder>/<out stem>/<experiment>/ and linked relatively. A header says how
to regenerate the document. A missing or unfinished folder is one clear error, before anything
is written.

Beside each experiment's figures the summary keeps a snapshot, results.json: the experiment's
results as the document shows them and its figures' captions. A snapshot folder (e.g.
docs/results/recipe-kitti) is accepted wherever an experiment folder is, so a document can be
regenerated on a machine that lacks some experiment folders (a fresh clone): the sections of the
missing ones come from their snapshots, unchanged.

Folders that hold parts of one experiment (its `--settings` / `--seeds` parts, or a snapshot
and the part trained in a later session: a machine keeps no experiment folder between
sessions) are merged into one section and one snapshot (`merge_parts`), checked to be parts of
the same plan on the same datasets.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from pathlib import Path

from simworld.config import ConfigError
from simworld.dataset.io import atomic_write_text

from cross.experiments.claims import claims_markdown, ladders, load_claims, plot_ladders
from cross.experiments.record import records_of
from cross.experiments.results import results_markdown


SNAPSHOT_KEY = "summary_snapshot"   # in a snapshot's results.json: {"figures": [[caption, file]]}


def is_snapshot(doc: dict) -> bool:
    return SNAPSHOT_KEY in doc


def load_experiment(exp_dir: Path) -> dict:
    """results.json of a finished experiment folder or of a summary's snapshot of one
    (ConfigError otherwise)."""
    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        raise ConfigError(f"{exp_dir}: no such experiment folder.")
    p = exp_dir / "results.json"
    if not p.is_file():
        raise ConfigError(f"{exp_dir}: not a finished experiment folder (no results.json); "
                          f"run `cross experiment EXPERIMENT --out {exp_dir}` to finish it.")
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError:
        raise ConfigError(f"{p}: not valid JSON.") from None
    if doc.get("complete") is False or not doc.get("rows"):
        n = len(doc.get("rows") or [])
        raise ConfigError(f"{exp_dir}: unfinished experiment ({n} of "
                          f"{doc.get('n_planned', '?')} runs); rerun "
                          f"`{doc.get('command', 'cross experiment')}` to finish it.")
    if is_snapshot(doc):   # checked when it was written; its runs live elsewhere
        for caption, name in doc[SNAPSHOT_KEY].get("figures", []):
            if not (exp_dir / name).is_file():
                raise ConfigError(f"{exp_dir}: snapshot figure {name} ({caption}) is missing.")
        return doc
    for r in records_of(doc, str(p)):
        run = exp_dir / r.run_rel if r.run_rel else Path(r.run_dir)
        if not (run / "done.json").is_file():
            raise ConfigError(f"{exp_dir}: run {r.name} is not finished ({run} has no "
                              f"done.json).")
    return doc


def as_given(doc: dict, exp_dir: Path) -> dict:
    """`doc` with its paths as the reader of the summary names them: the reproducing command's
    `--out` is `exp_dir` as given to `cross summarize` (the folder may have been renamed since
    it ran), and absolute paths next to the folder (its `--datasets`, adopted runs' donors)
    are written relative to it, e.g. `exp/datasets` rather than where `exp` links to."""
    exp_dir = Path(exp_dir)
    if exp_dir.is_absolute() or is_snapshot(doc):   # a snapshot is stored as it was given
        return doc
    prefix, given = str(exp_dir.resolve().parent) + os.sep, exp_dir.parent.as_posix() + "/"

    def rel(text: str) -> str:
        return text.replace(prefix, "" if given == "./" else given)

    out = dict(doc)
    if doc.get("command"):
        out["command"] = rel(re.sub(r"--out \S+", f"--out {exp_dir.as_posix()}", doc["command"]))
    if doc.get("rows"):
        out["rows"] = [dict(r, reused_from=rel(r["reused_from"])) if r.get("reused_from")
                       else r for r in doc["rows"]]
    return out


def _safe(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]", "-", s)


def experiment_figures(exp_dir: Path, doc: dict) -> list[tuple[str, Path, str]]:
    """(caption, source file, target file name) of every figure of one experiment."""
    if is_snapshot(doc):
        return [(caption, Path(exp_dir) / name, Path(name).name) for caption, name in
                doc[SNAPSHOT_KEY].get("figures", [])]
    out = [(p.stem, p, p.name) for p in sorted((Path(exp_dir) / "plots").glob("*.png"))]
    first: dict = {}
    for r in records_of(doc):
        key = (r.dataset, r.setting or r.name)
        if key not in first or r.seed < first[key].seed:
            first[key] = r
    for (ds, setting), r in first.items():
        run = Path(exp_dir) / r.run_rel if r.run_rel else Path(r.run_dir)
        for name, per_split in r.analyses.items():
            for split, a in per_split.items():
                for fig in a.get("figures") or []:
                    src = run / "analysis" / f"{name}-{split}" / fig
                    if src.is_file() and src.suffix.lower() == ".png":
                        cap = f"{name} · {ds} · {split} · {r.label or setting} · seed " \
                              f"{r.seed} · {Path(fig).stem}"
                        out.append((cap, src, _safe(f"{ds}-{setting}-seed{r.seed}-{name}-"
                                                    f"{split}-{fig}")))
    return out


PART_KEYS = ("experiment_file", "splits", "search", "analyses", "analysis_splits", "x_key")


def merge_parts(parts: list[tuple[Path, dict]]) -> dict:
    """One results document from folders that each hold a part of one experiment (e.g. a
    summary's snapshot of the runs trained in one session and an `--settings` / `--seeds` part
    trained in another: a machine keeps no experiment folder between sessions). The parts must
    agree on the experiment file, splits, search and analyses, on the definition of every
    setting and the fingerprint of every dataset they share, and hold no run twice; the merged
    document lists each part (folder, command, runs) under `parts`. ConfigError otherwise."""
    if len(parts) == 1:
        return parts[0][1]
    (first_dir, first), name = parts[0], parts[0][1]["experiment"]
    settings: dict[str, dict] = {}
    datasets: dict[str, dict] = {}
    rows: dict[str, dict] = {}
    merged_parts = []
    for exp_dir, doc in parts:
        for key in PART_KEYS:
            if doc.get(key) != first.get(key):
                raise ConfigError(f"{exp_dir} and {first_dir} hold parts of experiment "
                                  f"'{name}' that differ in '{key}' ({doc.get(key)!r} vs "
                                  f"{first.get(key)!r}); summarize one of them.")
        for s in doc.get("settings") or []:
            if settings.setdefault(s["name"], s) != s:
                raise ConfigError(f"{exp_dir}: setting '{s['name']}' of experiment '{name}' is "
                                  f"defined otherwise than in an earlier part "
                                  f"({s} vs {settings[s['name']]}).")
        for d in doc.get("datasets") or []:
            seen = datasets.setdefault(d["name"], d)
            if seen.get("fingerprint") != d.get("fingerprint"):
                raise ConfigError(f"{exp_dir}: dataset '{d['name']}' of experiment '{name}' has "
                                  f"fingerprint {d.get('fingerprint')}, an earlier part "
                                  f"{seen.get('fingerprint')}: the parts are not of one "
                                  "dataset; regenerate it or summarize one part.")
        for r in doc["rows"]:
            if r["name"] in rows:
                raise ConfigError(f"{exp_dir}: run '{r['name']}' of experiment '{name}' is "
                                  "also in an earlier part; summarize each run once.")
            rows[r["name"]] = r
        merged_parts += doc.get("parts") or [{
            "folder": str(exp_dir), "command": doc.get("command"),
            "runs": [r["name"] for r in doc["rows"]]}]
    not_trained = sorted({n for _, d in parts for n in d.get("not_trained") or []} - set(rows))
    order = list(settings)
    return {**first,
            "seeds": sorted({s for _, d in parts for s in d.get("seeds") or []}),
            "settings": list(settings.values()), "datasets": list(datasets.values()),
            "n_planned": len(rows) + len(not_trained),
            "complete": all(d.get("complete", True) for _, d in parts),
            "not_trained": not_trained,
            "time": {"runs_s": sum((d.get("time") or {}).get("runs_s", 0.0) for _, d in parts)},
            "parts": merged_parts,
            "rows": sorted(rows.values(), key=lambda r: (
                order.index(r["setting"]) if r.get("setting") in order else len(order),
                r["dataset"], r.get("seed", 0)))}


def load_experiments(exp_dirs) -> list[tuple[list[tuple[Path, dict]], dict]]:
    """The experiments of `exp_dirs` (checked as `load_experiment` does, paths as given), each
    as (its folders with their own documents, the document merged from them: `merge_parts`),
    in first-seen order."""
    by_name: dict[str, list[tuple[Path, dict]]] = {}
    for d in exp_dirs:
        doc = as_given(load_experiment(Path(d)), Path(d))
        by_name.setdefault(doc["experiment"], []).append((Path(d), doc))
    return [(parts, merge_parts(parts)) for parts in by_name.values()]


def _part_figures(parts: list[tuple[Path, dict]]) -> list[tuple[str, bytes, str]]:
    """(caption, bytes, target name) of the figures of an experiment's folders; a later part's
    figure whose name an earlier part has (each part draws its own error CDFs) is kept as
    `part<j>-<name>`, its caption naming the part's folder, j the part's index or the next one
    free (a merged snapshot already holds `part1-...` figures of its own parts)."""
    out, earlier = [], set()   # the names the earlier parts' figures were given
    for k, (exp_dir, part_doc) in enumerate(parts):
        mine = []
        for caption, src, name in experiment_figures(exp_dir, part_doc):
            if name in earlier:
                j = k
                while f"part{j}-{name}" in earlier:
                    j += 1
                name, caption = f"part{j}-{name}", f"{caption} (part {exp_dir})"
            mine.append((caption, src.read_bytes(), name))
        out += mine
        earlier |= {name for _, _, name in mine}
    return out


def summarize_command(exp_dirs, out, options: str = "") -> str:
    """The `cross summarize` call that writes `out` from `exp_dirs`, named in its header."""
    return f"cross summarize {' '.join(str(d) for d in exp_dirs)}{options} --out {out}"


def summarize_claims(exp_dirs: list[str | Path], claims_path: str | Path,
                     out: str | Path) -> Path:
    """Write the claims document `out` (cross/experiments/claims.py) from the finished experiments."""
    claims = load_claims(claims_path)
    docs = {d["experiment"]: d for _, d in load_experiments(exp_dirs)}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    command = summarize_command(exp_dirs, out, f" --claims {claims_path}")
    fig_root = out.parent / out.stem       # docs/claims.md -> docs/claims/<table>.png
    if fig_root.is_dir():                  # stale pictures of an earlier summary
        shutil.rmtree(fig_root)
    figures = [(table, os.path.relpath(plot_ladders(table, chains,
                                                    fig_root / f"{_safe(table)}.png"),
                                       out.parent))
               for table, chains in ladders(claims, docs).items()]
    atomic_write_text(out, claims_markdown(claims, docs, str(claims_path), command, figures))
    return out


def summarize(exp_dirs: list[str | Path], out: str | Path, *, command: str | None = None,
              notes: list[str] = ()) -> Path:
    """Write the document `out` (and its figure folder next to it); returns `out`. `notes`:
    caveats printed under the header, e.g. that a scenario changed since some runs."""
    if not exp_dirs:
        raise ConfigError("summarize needs at least one experiment folder.")
    out = Path(out)
    # all checked first
    docs = load_experiments(exp_dirs)
    fig_root = out.parent / out.stem
    command = command or summarize_command([Path(d) for d in exp_dirs], out,
                                           "".join(f' --note "{n}"' for n in notes))
    parts = ["# Results of the experiments", "",
             f"Generated by `{command}` from the experiment folders "
             + ", ".join(f"`{d}`" for parts_, _ in docs for d, _ in parts_)
             + "; do not edit by hand. To regenerate it, run each experiment's command "
             "(below; finished runs are skipped) and then "
             f"the command above. Figures are copied to `{fig_root.name}/<experiment>/`.", ""]
    parts += [f"> Note: {n}\n" for n in notes]
    parts += ["| experiment | runs | command |", "|---|---|---|"]
    for _, d in docs:
        parts.append(f"| [{d['experiment']}](#experiment-{d['experiment'].lower()}) | "
                     f"{len(d['rows'])} | `{d.get('command', '?')}` |")
    parts.append("")
    out.parent.mkdir(parents=True, exist_ok=True)
    copied: dict[str, Path] = {}   # sha256 -> copy: a figure shared by experiments (an adopted
    for parts_, doc in docs:       # run's analysis) is stored once and linked from each
        target = fig_root / doc["experiment"]
        sources = _part_figures(parts_)
        if target.is_dir():        # stale figures of an earlier summary (read above: the
            shutil.rmtree(target)  # folder may be this experiment's own snapshot)
        target.mkdir(parents=True)
        figures, kept = [], []
        for caption, data, name in sources:
            digest = hashlib.sha256(data).hexdigest()
            if digest not in copied:
                (target / name).write_bytes(data)
                copied[digest] = target / name
            figures.append((caption, os.path.relpath(copied[digest], out.parent)))
            kept.append([caption, os.path.relpath(copied[digest], target)])
        snapshot = {k: v for k, v in doc.items() if k != SNAPSHOT_KEY}
        atomic_write_text(target / "results.json", json.dumps(
            {**snapshot, SNAPSHOT_KEY: {"figures": kept}}, indent=1) + "\n")
        parts += [results_markdown(doc, level=2, figures=figures), ""]
    atomic_write_text(out, "\n".join(parts))
    return out
