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

where the spread is the sum of the two sides' stds over seeds, except when both sides are the
same runs (one row read at two settings, splits or analysis rows: known vs unknown
orientation, same-area vs cross-area, exhaustive vs c2f): then it is the std of the per-seed
change, since the seeds' common spread cancels;
- **not run**: the experiment is not among the given folders (or lacks the rows).

A claim of `kind: bound` says a change costs little ("only mildly", "a smaller gap",
"remains robust"), so its verdict is about the size of the cost, measured relative to the
row it starts from (the testbed's errors are larger than the paper's, so absolute metres would
judge the testbed's scale, not the claim): with the paper's relative cost p = (after - before)
/ before and the bound b = max(2 p, 10 %), it **holds** when the testbed's relative cost is at
most b (an improvement included), **does not hold** when it exceeds b by more than the spread,
and is **inconclusive** in between (or with one seed).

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
from cross.experiments.results import _cell, mean_std, row_label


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
    split: Optional[str] = None        # overrides the measure's (same-area vs cross-area)


class Claim(StrictModel):
    id: str = Field(pattern=r"^[a-z0-9-]+$")
    words: str                         # the paper's words
    table: str                         # e.g. tab:ablation
    measure: Measure
    before: Side
    after: Side
    better: Literal["lower", "higher"] = "lower"
    kind: Literal["change", "bound"] = "change"   # bound: the claim is that the cost is small
    unit: str = "m"
    why: str = ""                      # may hold {explain}
    explain: Optional[Measure] = None


class Untested(StrictModel):
    """A claim of the paper the testbed does not test, and why (e.g. it compares CROSS with
    another method, which is out of the testbed's scope)."""
    words: str
    table: str
    reason: str


class ClaimsFile(StrictModel):
    claims: list[Claim] = Field(min_length=1)
    untested: list[Untested] = []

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
    """The claim's measure with the side's own setting / row / split where it gives one."""
    upd = {k: v for k, v in (("setting", side.setting), ("row", side.row), ("split", side.split))
           if v is not None}
    return m.model_copy(update=upd)


def _summary(values: dict[int, float]) -> tuple[float, float, int] | None:
    """(mean, std, seeds) of per-seed values, or None when there are none."""
    return mean_std(values.values()) if values else None


def _figure(docs: dict[str, dict], m: Measure, label: str) -> tuple[float, float, int] | None:
    """(mean, std, seeds) of `m.metric` for row `label`, or None when not measured."""
    return _summary(_seed_values(docs, m, label))


def _values(docs: dict[str, dict], m: Measure, label: str) -> list[float]:
    """The per-seed values of `m.metric` for row `label` (none when not measured)."""
    return list(_seed_values(docs, m, label).values())


def _seed_values(docs: dict[str, dict], m: Measure, label: str) -> dict[int, float]:
    """{seed: value of `m.metric`} for the runs of row `label` (empty when not measured); a
    measure without a setting reads each run's first one."""
    doc = docs.get(m.experiment)
    out: dict[int, float] = {}
    for r in records_of(doc) if doc is not None else []:
        if r.dataset != m.dataset or row_label(r) != label:
            continue
        if m.analysis is not None:
            doc_a = (r.analyses.get(m.analysis) or {}).get(m.split) or {}
            v = ((doc_a.get("rows") or {}).get(m.row or "") or {}).get(m.metric)
        else:
            by = (r.metrics.get(m.split) or {}).get("by_setting") or []
            s = next((x for x in by if m.setting is None or x["setting"] == m.setting), None)
            v = None if s is None else s.get(m.metric)
        if v is not None:
            out[r.seed] = float(v)
    return out


def _search_versions(docs: dict[str, dict], m: Measure, label: str) -> set:
    """The SEARCH_VERSIONs (None: unrecorded) of the runs a localization measure reads for
    row `label`; empty for an analysis measure (semantics, depth: no search)."""
    doc = docs.get(m.experiment)
    if m.analysis is not None or doc is None:
        return set()
    return {r.search_version for r in records_of(doc)
            if r.dataset == m.dataset and row_label(r) == label}


def _paired(before: dict[int, float], after: dict[int, float]) -> tuple[float, float, int] | None:
    """(mean, std, seeds) of the per-seed change after - before over the seeds both sides have,
    for two sides that are the same runs (one row label read at two settings, splits or
    analysis rows): the seeds' own spread cancels and the change's std is the spread that
    judges it. None with fewer than 2 such seeds."""
    common = sorted(set(before) & set(after))
    out = mean_std([after[k] - before[k] for k in common])
    return out if out[2] >= 2 else None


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
            if side.label in seen.setdefault(key, set()):   # one row, one rung
                continue
            seen[key].add(side.label)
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
            paper_before: float, paper_after: float, spread: float | None = None) -> str:
    """See the module docstring (direction and size against the paper's change); `spread`:
    the change's own std when both sides are the same runs (default: the sum of the stds)."""
    if min(before[2], after[2]) < 2:
        return "inconclusive (one seed)"
    d, D = after[0] - before[0], paper_after - paper_before
    if abs(d) <= (before[1] + after[1] if spread is None else spread):
        return "inconclusive (spread overlaps)"
    if D == 0 or math.copysign(1, d) != math.copysign(1, D):
        return "does not hold"
    ratio = abs(d) / abs(D)
    return "holds" if 0.5 <= ratio <= 2.0 else "holds in order, not in size"


BOUND_FLOOR = 0.10   # a bound claim's smallest allowed relative cost (the paper's may be ~0)


def bound_verdict(before: tuple[float, float, int], after: tuple[float, float, int],
                  paper_before: float, paper_after: float, better: str = "lower",
                  spread: float | None = None) -> str:
    """A `kind: bound` claim's verdict (module docstring): the testbed's relative cost
    against max(2 x the paper's, 10 %); `spread` as for `verdict`."""
    if min(before[2], after[2]) < 2:
        return "inconclusive (one seed)"
    sign = 1.0 if better == "lower" else -1.0           # cost = a worse figure
    cost = sign * (after[0] - before[0]) / abs(before[0])
    spread = (before[1] + after[1] if spread is None else spread) / abs(before[0])
    bound = max(2.0 * sign * (paper_after - paper_before) / abs(paper_before), BOUND_FLOOR)
    if cost <= bound:
        return "holds"
    return "does not hold" if cost - spread > bound else "inconclusive (spread overlaps)"


def _fmt_pair(pair: tuple[float, float, int] | None, unit: str) -> str:
    if pair is None:
        return ""
    return f"; change per seed {pair[0]:+.3g} ± {pair[1]:.2g} {unit}".rstrip()


def _fmt(x: tuple[float, float, int] | None, unit: str) -> str:
    return "n/a" if x is None else f"{_cell(*x)} {unit}".rstrip()


def claims_markdown(claims: ClaimsFile, docs: dict[str, dict], source: str,
                    command: str | None = None, figures: list[tuple[str, str]] = ()) -> str:
    """The claims table; `docs`: {experiment name: results.json} of the given folders;
    `command`: the `cross summarize` call that wrote it, named in the header; `figures`:
    (table, relative path) of each table's ladder picture (`plot_ladders`), shown below."""
    lines = ["| claim (the paper's words) | table | paper | testbed (mean ± std, seeds) | verdict "
             "| why |", "|---|---|---|---|---|---|"]
    counts: dict[str, int] = {}
    for c in claims.claims:
        sa, sb = (_seed_values(docs, _side_measure(c.measure, side), side.label)
                  for side in (c.before, c.after))
        a, b = _summary(sa), _summary(sb)
        pair = _paired(sa, sb) if c.before.label == c.after.label else None
        spread = None if pair is None else pair[1]
        versions = set().union(*(_search_versions(docs, _side_measure(c.measure, side),
                                                  side.label) for side in (c.before, c.after)))
        if a is None or b is None:
            v = "not run"
        elif len(versions) > 1:   # parts of an experiment searched with different code
            v = "inconclusive (searched with different code)"
        elif c.kind == "bound":
            v = bound_verdict(a, b, c.before.paper, c.after.paper, c.better, spread)
        else:
            v = verdict(a, b, c.before.paper, c.after.paper, spread)
        counts[v] = counts.get(v, 0) + 1
        explain = "n/a"
        if c.explain is not None:
            e = _figure(docs, c.explain, c.explain.label or "")
            explain = _fmt(e, c.unit)
        why = c.why.replace("{explain}", explain) if v != "not run" else \
            f"run `{c.measure.experiment}` (scenarios/experiments/{c.measure.experiment}.yaml)"
        lines.append(
            f"| {c.words}{' *(bound)*' if c.kind == 'bound' else ''} | {c.table} | "
            f"{c.before.name} {c.before.paper:g} → {c.after.name} "
            f"{c.after.paper:g} {c.unit} | {c.before.name} {_fmt(a, c.unit)} → {c.after.name} "
            f"{_fmt(b, c.unit)}{_fmt_pair(pair, c.unit)} | **{v}** | {why} |")
    head = ["# The paper's claims, tested", "",
            f"Generated by `{command or f'cross summarize ... --claims {source}'}` from the "
            "experiment folders; "
            "do not edit by hand. Each row compares two rows of one of the paper's tables with "
            "the same two configurations on the testbed (test splits, mean ± std over seeds). "
            "Verdicts: holds (same direction, beyond the spread, within 2x of the paper's "
            "change), holds in order, not in size, does not hold (opposite direction beyond the "
            "spread), inconclusive (within the spread, or one seed, or sides searched with "
            "different code: parts of an experiment evaluated before and after a search "
            "change), not run; the spread is the "
            "sum of the two sides' stds, or the std of the per-seed change where both sides are "
            "the same runs (read at two settings or splits). Rows marked "
            "*(bound)* claim that a cost is small: they hold when the testbed's relative cost "
            "is at most twice the paper's (at least 10 %), do not hold when it is larger beyond "
            "the spread (cross/experiments/claims.py).",
            "", "Tally: " + ", ".join(f"{k}: {n}" for k, n in sorted(counts.items())), ""]
    tail = []
    if claims.untested:
        tail = ["", "## Claims the testbed does not test", "",
                "| claim (the paper's words) | table | why not |", "|---|---|---|"]
        tail += [f"| {u.words} | {u.table} | {u.reason} |" for u in claims.untested]
    if figures:
        tail += ["", "## Ladders", "", "Each of the paper's tables with claims chained on one "
                "measure: the paper's rows (diamonds) against the testbed's mean ± std over "
                "seeds (error bars) and each seed (dots).", ""]
        for table, rel in figures:
            tail += [f"![{table}]({rel})", ""]
    return "\n".join(head + lines + tail).rstrip("\n") + "\n"
