"""The paper's claims, tested: `cross summarize EXP_DIR ... --claims scenarios/claims/cross-paper.yaml
--out docs/claims.md`.

A claims file lists, per claim of ../shared/paper/cross-paper.tex, its words, the table it
comes from, the two rows it compares (e.g. +3DGA -> +SAM) with the paper's figures, and where
the testbed measures the same comparison: an experiment (by name), dataset, split, evaluation
setting, metric and the two row labels. `claims_markdown` reads the experiments' results.json
rows and gives each claim the testbed's figures (mean ± std over seeds) and a verdict:

- **holds**: same direction as the paper, the change beyond the spread (the sum of the two
  stds) and within a factor 2 of the paper's change;
- **holds in order, not in size**: same direction, beyond the spread, more than a factor 2
  off the paper's change;
- **does not hold**: the opposite direction, beyond the spread;
- **inconclusive**: the change is within the spread, or a side has fewer than 2 seeds;
- **not run**: the experiment is not among the given folders (or lacks the rows).

Each claim's `why` is a sentence of the claims file in which `{explain}` is replaced by a
figure read the same way from another experiment (an oracle swap, a sweep), so the explanation
follows the measurements too. Nothing in docs/claims.md is typed by hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from pydantic import Field, model_validator

from simworld.config import StrictModel, load_config

from cross.experiments.record import records_of
from cross.experiments.results import _cell, grouped, grouped_analyses, mean_std


class Measure(StrictModel):
    """Where a figure lives in an experiment's rows: an evaluation metric (`setting`,
    `metric`), or with `analysis` a metric of one of that analysis's rows (`row`)."""
    experiment: str
    dataset: str
    split: str = "test_same"
    setting: Optional[str] = None      # evaluation setting name; None: the first one
    metric: str = "loc_median_m"
    analysis: Optional[str] = None     # e.g. depth, semantics, geometry, oracle
    row: Optional[str] = None          # the analysis row, e.g. model, trained, ground_to_ground
    label: Optional[str] = None        # row label (variant / grid label), for `explain`


class Side(StrictModel):
    label: str                         # the testbed's row label
    paper: float                       # the paper's figure for this row
    name: str                          # how the paper names the row ("+3DGA")
    setting: Optional[str] = None      # overrides the measure's (sides at two noise levels)
    row: Optional[str] = None          # overrides the measure's (two rows of one analysis)


class Claim(StrictModel):
    id: str = Field(pattern=r"^[a-z0-9-]+$")
    words: str                         # the paper's words
    table: str                         # e.g. tab:ablation
    measure: Measure
    before: Side
    after: Side
    better: Literal["lower", "higher"] = "lower"
    unit: str = "m"
    why: str = ""                      # may hold {explain}
    explain: Optional[Measure] = None


class ClaimsFile(StrictModel):
    claims: list[Claim] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique_ids(self):
        ids = [c.id for c in self.claims]
        dup = next((i for i in ids if ids.count(i) > 1), None)
        if dup is not None:
            raise ValueError(f"claim id '{dup}' appears twice")
        return self


def load_claims(path: str | Path) -> ClaimsFile:
    return load_config(ClaimsFile, path)


def _side_measure(m: Measure, side: Side) -> Measure:
    """The claim's measure with the side's own setting / row where it gives one."""
    upd = {k: v for k, v in (("setting", side.setting), ("row", side.row)) if v is not None}
    return m.model_copy(update=upd)


def _side(docs: dict[str, dict], m: Measure, side: Side) -> tuple[float, float, int] | None:
    return _figure(docs, _side_measure(m, side), side.label)


def _figure(docs: dict[str, dict], m: Measure, label: str) -> tuple[float, float, int] | None:
    """(mean, std, seeds) of `m.metric` for row `label`, or None when not measured."""
    out = mean_std(_values(docs, m, label))
    return out if out[2] else None


def _values(docs: dict[str, dict], m: Measure, label: str) -> list[float]:
    """The per-seed values of `m.metric` for row `label` (none when not measured)."""
    doc = docs.get(m.experiment)
    if doc is None:
        return []
    if m.analysis is not None:
        per = grouped_analyses(records_of(doc)).get((m.dataset, m.analysis, m.split), {})
        vals = ((per.get(label) or {}).get(m.row or "") or {}).get(m.metric)
        return [v for v in vals or [] if v is not None]
    groups = grouped(records_of(doc))
    keys = [k for k in groups if k[0] == m.dataset and k[1] == m.split
            and (m.setting is None or k[2] == m.setting)]
    if not keys or label not in groups[keys[0]]:
        return []
    return [v for v in (s.get(m.metric) for s in groups[keys[0]][label]) if v is not None]


@dataclass
class Rung:
    """One row of a paper table on a ladder: the paper's figure and the testbed's seeds."""
    name: str
    paper: float
    values: list[float]


def ladders(claims: ClaimsFile, docs: dict[str, dict]) -> dict[str, list[tuple[str, list[Rung]]]]:
    """{table: [(what, rungs)]}: the claims of one table that compare rows on one measure
    (experiment, dataset, split, setting, analysis, row, metric) chained into one ladder, its
    rows in the claims' order (tab:ablation's baseline -> +3DGA -> +SAM -> CROSS), each with
    the paper's figure and the testbed's per-seed values; only ladders with a measured row."""
    chains: dict[tuple, list[Rung]] = {}
    seen: dict[tuple, set] = {}
    for c in claims.claims:
        for side in (c.before, c.after):
            m = _side_measure(c.measure, side)
            key = (c.table, m.experiment, m.dataset, m.split, m.setting, m.analysis, m.row,
                   m.metric, c.unit)
            if (side.label, side.name) in seen.setdefault(key, set()):
                continue
            seen[key].add((side.label, side.name))
            chains.setdefault(key, []).append(Rung(side.name, side.paper,
                                                   _values(docs, m, side.label)))
    out: dict[str, list] = {}
    for key, rungs in chains.items():
        table, exp, ds, split, setting, analysis, row, metric, unit = key
        if len(rungs) < 2 or not any(r.values for r in rungs):
            continue
        where = " · ".join(str(x) for x in (exp, ds, split, setting or analysis, row) if x)
        out.setdefault(table, []).append((f"{metric}{f' ({unit})' if unit else ''}: {where}",
                                          rungs))
    return out


def _seeds(n: int) -> str:
    return "not run" if n == 0 else "1 seed" if n == 1 else f"{n} seeds"


def plot_ladders(table: str, chains: list[tuple[str, list[Rung]]], path: Path) -> Path:
    """One panel per ladder of `table`: the paper's figure per row (diamonds, dashed) against
    the testbed's mean ± std over seeds (error bars, solid) and each seed (dots)."""
    matplotlib.use("Agg")
    fig, axes = plt.subplots(1, len(chains), figsize=(4.6 * len(chains), 3.8), dpi=100,
                             squeeze=False)
    for ax, (what, rungs) in zip(axes[0], chains):
        x = np.arange(len(rungs))
        ax.plot(x, [r.paper for r in rungs], "D--", color="0.25", mfc="white", label="paper")
        stats = [mean_std(r.values) for r in rungs]
        have = [i for i, st in enumerate(stats) if st[2]]
        ax.errorbar([x[i] for i in have], [stats[i][0] for i in have],
                    yerr=[stats[i][1] for i in have], fmt="o-", color="tab:blue", capsize=4,
                    label="testbed, mean ± std")
        for i in have:
            ax.plot(np.full(len(rungs[i].values), x[i] + 0.08), rungs[i].values, ".",
                    color="tab:blue", alpha=0.5)
        ax.set_xticks(x, [f"{r.name}\n({_seeds(len(r.values))})" for r in rungs], fontsize=8)
        ax.set_title(what, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{table}: the paper's rows against the testbed's", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def verdict(before: tuple[float, float, int], after: tuple[float, float, int],
            paper_before: float, paper_after: float) -> str:
    """See the module docstring (direction and size against the paper's change)."""
    if min(before[2], after[2]) < 2:
        return "inconclusive (one seed)"
    d, D = after[0] - before[0], paper_after - paper_before
    if abs(d) <= before[1] + after[1]:
        return "inconclusive (spread overlaps)"
    if D == 0 or math.copysign(1, d) != math.copysign(1, D):
        return "does not hold"
    ratio = abs(d) / abs(D)
    return "holds" if 0.5 <= ratio <= 2.0 else "holds in order, not in size"


def _fmt(x: tuple[float, float, int] | None, unit: str) -> str:
    return "n/a" if x is None else f"{_cell(*x)} {unit}"


def claims_markdown(claims: ClaimsFile, docs: dict[str, dict], source: str,
                    command: str | None = None, figures: list[tuple[str, str]] = ()) -> str:
    """The claims table; `docs`: {experiment name: results.json} of the given folders;
    `command`: the `cross summarize` call that wrote it, named in the header; `figures`:
    (table, relative path) of each table's ladder picture (`plot_ladders`), shown below."""
    lines = ["| claim (the paper's words) | table | paper | testbed (mean ± std, seeds) | verdict "
             "| why |", "|---|---|---|---|---|---|"]
    counts: dict[str, int] = {}
    for c in claims.claims:
        a, b = _side(docs, c.measure, c.before), _side(docs, c.measure, c.after)
        v = "not run" if a is None or b is None else verdict(a, b, c.before.paper, c.after.paper)
        counts[v] = counts.get(v, 0) + 1
        explain = "n/a"
        if c.explain is not None:
            e = _figure(docs, c.explain, c.explain.label or "")
            explain = _fmt(e, c.unit)
        why = c.why.replace("{explain}", explain) if v != "not run" else \
            f"run `{c.measure.experiment}` (scenarios/experiments/{c.measure.experiment}.yaml)"
        lines.append(
            f"| {c.words} | {c.table} | {c.before.name} {c.before.paper:g} → {c.after.name} "
            f"{c.after.paper:g} {c.unit} | {c.before.name} {_fmt(a, c.unit)} → {c.after.name} "
            f"{_fmt(b, c.unit)} | **{v}** | {why} |")
    head = ["# The paper's claims, tested", "",
            f"Generated by `{command or f'cross summarize ... --claims {source}'}` from the "
            "experiment folders; "
            "do not edit by hand. Each row compares two rows of one of the paper's tables with "
            "the same two configurations on the testbed (test splits, mean ± std over seeds). "
            "Verdicts: holds (same direction, beyond the spread, within 2x of the paper's "
            "change), holds in order, not in size, does not hold (opposite direction beyond the "
            "spread), inconclusive (within the spread, or one seed), not run (cross/experiments/claims.py).",
            "", "Tally: " + ", ".join(f"{k}: {n}" for k, n in sorted(counts.items())), ""]
    tail = []
    if figures:
        tail = ["", "## Ladders", "", "Each of the paper's tables with claims chained on one "
                "measure: the paper's rows (diamonds) against the testbed's mean ± std over "
                "seeds (error bars) and each seed (dots).", ""]
        for table, rel in figures:
            tail += [f"![{table}]({rel})", ""]
    return "\n".join(head + lines + tail).rstrip("\n") + "\n"
