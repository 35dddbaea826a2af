"""The typed row of an experiment's results.json: one finished run (`RunRecord`).

Written by cross/experiments/experiment.py (`to_json`: the row's JSON keys in this order) and
read back by results.py, summary.py and claims.py (`records_of`, `from_json`); every field is
described here once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any, Optional

from simworld.config import ConfigError


@dataclass
class RunTime:
    """Wall seconds: training (summed over resumed sessions), evaluation, analyses."""
    train_s: float = 0.0
    eval_s: float = 0.0
    analysis_s: float = 0.0

    @classmethod
    def from_json(cls, times: dict | None) -> "RunTime":
        """From timing.json / a results row's `time` (missing or null: 0)."""
        times = times or {}
        return cls(**{f.name: float(times.get(f.name) or 0.0) for f in fields(cls)})


@dataclass
class RunRecord:
    name: str                               # the run's folder name, <setting>-seed<k>
    dataset: str                            # the experiment's dataset entry name
    settings: dict[str, Any]                # the setting's training overrides (dotted keys)
    variant: Optional[str] = None           # its variant name (None: no variants)
    label: Optional[str] = None             # its row label in the tables
    setting: Optional[str] = None           # the setting's name
    group: Optional[str] = None             # the curve it belongs to in knob plots
    x: Optional[float] = None               # the knob value (x_key / a variant's x)
    seed: int = 0
    dataset_key: Optional[str] = None       # sha256 key of the generated dataset (None: a path)
    scenario_overrides: Optional[dict[str, Any]] = None
    dataset_fingerprint: Optional[str] = None
    run_dir: str = ""                       # absolute path when written
    run_rel: Optional[str] = None           # run_dir relative to the experiment folder
    metrics: dict[str, dict] = field(default_factory=dict)   # split -> metrics-SPLIT.json
    search_version: Optional[int] = None    # SEARCH_VERSION its metrics were searched with
                                            # (None: recorded before rows held it)
    reused_from: Optional[str] = None       # the run whose checkpoints were adopted
    time: RunTime = field(default_factory=RunTime)
    # analysis -> split -> {"rows": {row: {metric: float | None}}, "figures", "notes", "time_s"}
    analyses: dict[str, dict[str, dict]] = field(default_factory=dict)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, row: dict, source: str = "results.json") -> "RunRecord":
        known = {f.name for f in fields(cls)}
        extra = sorted(set(row) - known)
        if extra:
            raise ConfigError(f"{source}: a run row has unknown key '{extra[0]}'.")
        for key in ("name", "dataset", "settings"):
            if key not in row:
                raise ConfigError(f"{source}: a run row lacks '{key}'.")
        values = {k: v for k, v in row.items() if v is not None}   # null: the field's default
        values["time"] = RunTime.from_json(row.get("time"))
        values["analyses"] = row.get("analyses") or {}
        values["metrics"] = row.get("metrics") or {}
        return cls(**values)


def records_of(doc: dict, source: str = "results.json") -> list[RunRecord]:
    """The run rows of a results.json document."""
    return [RunRecord.from_json(r, source) for r in doc.get("rows") or []]
