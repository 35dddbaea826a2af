"""The experiment YAML schema (`ExperimentConfig`) and its settings (variants x grid points);
cross/experiments/experiment.py describes the format."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Literal, Optional

from pydantic import Field, model_validator

from simworld.config import StrictModel

from cross.analysis.registry import ANALYSES

SAFE_NAME = r"^[A-Za-z0-9][A-Za-z0-9._=+-]*$"
SCENARIO_PREFIX = "scenario."
RESERVED_KEYS = ("seed", "data.cache_dir")   # set per run by the experiment


class DatasetEntry(StrictModel):
    name: str = Field(pattern=SAFE_NAME)
    scenario: Optional[str] = None
    path: Optional[str] = None
    limit: Optional[int] = Field(None, ge=1)
    seed: Optional[int] = Field(None, ge=0)
    train_config: Optional[str] = None

    @model_validator(mode="after")
    def _one(self) -> "DatasetEntry":
        if (self.scenario is None) == (self.path is None):
            raise ValueError(f"dataset '{self.name}' needs exactly one of 'scenario' or 'path'")
        return self


class Variant(StrictModel):
    name: str = Field(pattern=SAFE_NAME)
    overrides: dict[str, Any] = Field(default_factory=dict)
    x: Optional[float] = None        # the numeric knob value of this variant (x_key plots)


def _check_keys(keys, where: str) -> None:
    for k in keys:
        if not k or any(not p for p in k.split(".")):
            raise ValueError(f"{where} key '{k}' is not a dotted key")
        if k in RESERVED_KEYS:
            raise ValueError(f"{where} key '{k}' is set per run by the experiment "
                             f"(seeds, DIR/cache)")
        if k == "scenario" or k == SCENARIO_PREFIX.rstrip("."):
            raise ValueError(f"{where} key '{k}' needs a scenario key after 'scenario.'")


def _numeric(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class ExperimentConfig(StrictModel):
    name: str = Field(pattern=SAFE_NAME)
    datasets: list[DatasetEntry] = Field(min_length=1)
    train_config: Optional[str] = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    variants: list[Variant] = Field(default_factory=list)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1)
    splits: list[str] = Field(default_factory=lambda: ["test_same"], min_length=1)
    max_eval_samples: Optional[int] = Field(None, ge=1)
    search: Optional[Literal["exhaustive", "c2f"]] = None
    analyses: list[str] = Field(default_factory=list)
    analysis_splits: Optional[list[str]] = Field(None, min_length=1)
    max_analysis_samples: Optional[int] = Field(None, ge=1)
    x_key: Optional[str] = None

    @model_validator(mode="after")
    def _configs(self) -> "ExperimentConfig":
        for d in self.datasets:
            if d.train_config is None and self.train_config is None:
                raise ValueError(f"dataset '{d.name}' has no train_config and the experiment "
                                 "gives none")
        names = [d.name for d in self.datasets]
        if len(set(names)) != len(names):
            raise ValueError("dataset names must be unique")
        for k, v in self.grid.items():
            if not v:
                raise ValueError(f"grid '{k}' lists no values")
        _check_keys(self.overrides, "overrides")
        _check_keys(self.grid, "grid")
        vnames = [v.name for v in self.variants]
        if len(set(vnames)) != len(vnames):
            raise ValueError("variant names must be unique")
        for v in self.variants:
            _check_keys(v.overrides, f"variant '{v.name}'")
            clash = sorted(set(v.overrides) & set(self.grid))
            if clash:
                raise ValueError(f"grid key '{clash[0]}' is also set by variant '{v.name}'")
        if len(set(self.seeds)) != len(self.seeds) or any(s < 0 for s in self.seeds):
            raise ValueError("seeds must be distinct integers >= 0")
        for a in self.analyses:
            if a not in ANALYSES:
                raise ValueError(f"unknown analysis '{a}', expected one of "
                                 f"{', '.join(ANALYSES)}")
        if self.analysis_splits is not None and not self.analyses:
            raise ValueError("analysis_splits is given but no analyses are")
        if self.x_key is not None:
            if self.x_key in self.grid:
                if not all(_numeric(v) for v in self.grid[self.x_key]):
                    raise ValueError(f"x_key '{self.x_key}': every grid value must be a number")
            elif not self.variants or any(v.x is None for v in self.variants):
                raise ValueError(f"x_key '{self.x_key}' is not a grid key, so every variant "
                                 "needs its numeric 'x'")
        return self


# ---------------------------------------------------------------------------------------------
# settings


def leaf(key: str) -> str:
    return key.split(".")[-1]


def value_token(v) -> str:
    """A filesystem-safe text of one override value (lists 'x'-joined, mappings hashed)."""
    if isinstance(v, (list, tuple)):
        return "x".join(value_token(e) for e in v) or "none"
    if isinstance(v, dict) or not isinstance(v, (str, int, float, bool, type(None))):
        blob = json.dumps(v, sort_keys=True, default=str)
        return "h" + hashlib.sha256(blob.encode()).hexdigest()[:8]
    return re.sub(r"[^A-Za-z0-9._+-]", "-", str(v))


def setting_name(setting: dict) -> str:
    """The grid part of a setting name: `<leaf>=<value>` joined with '_' ('default' if none)."""
    return "_".join(f"{leaf(k)}={value_token(v)}" for k, v in setting.items()) or "default"


@dataclass(frozen=True)
class Setting:
    """One row of the comparison: a variant (or none) combined with one grid point."""
    name: str                   # run folder stem, filesystem-safe
    label: str                  # table label
    variant: Optional[str]
    grid: dict                  # this grid point's values
    overrides: dict             # variant then grid (dotted; scenario.* included)
    x: Optional[float]          # the knob value (x_key), if any
    group: str                  # label without the knob (one line per group in plots)

    @property
    def train_overrides(self) -> dict:
        return {k: v for k, v in self.overrides.items() if not k.startswith(SCENARIO_PREFIX)}

    @property
    def scenario_overrides(self) -> dict:
        return {k[len(SCENARIO_PREFIX):]: v for k, v in self.overrides.items()
                if k.startswith(SCENARIO_PREFIX)}


def grid_settings(exp: ExperimentConfig) -> list[dict]:
    keys = list(exp.grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(exp.grid[k] for k in keys))]


def _grid_label(grid: dict, skip: Optional[str] = None) -> str:
    return ", ".join(f"{leaf(k)}={value_token(v)}" for k, v in grid.items() if k != skip)


def settings_of(exp: ExperimentConfig) -> list[Setting]:
    out = []
    for var in (exp.variants or [None]):
        for grid in grid_settings(exp):
            parts = ([var.name] if var else []) + ([setting_name(grid)] if grid else [])
            name = "_".join(parts) or "default"
            label = ", ".join(p for p in ([var.name] if var else []) + [_grid_label(grid)] if p)
            if exp.x_key is not None and exp.x_key in grid:
                x = float(grid[exp.x_key])
                rest = [var.name] if var else []
                rest += [_grid_label(grid, skip=exp.x_key)]
            else:
                x = var.x if (var is not None and exp.x_key is not None) else None
                rest = [_grid_label(grid)] if x is not None else [label]
            group = ", ".join(p for p in rest if p) or "all"
            ov = dict(var.overrides) if var else {}
            ov.update(grid)
            out.append(Setting(name, label or "default", var.name if var else None, grid, ov,
                               x, group))
    return out


