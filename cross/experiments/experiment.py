"""`cross experiment EXPERIMENT --out DIR`: a grid of train / eval / analysis runs, one comparison.

Experiment YAML (scenarios/experiments/*.yaml; validated strictly, every run's config before
any work; docs/experiments.md describes the shipped ones):

    name: supervision
    datasets:                       # each generated once, or an existing folder (path:)
      - {name: vigor, scenario: scenarios/vigor-like.yaml, limit: 400,
         train_config: "scenarios/train/vigor-{supervision}.yaml"}
    train_config: scenarios/train/tiny.yaml     # default for datasets without their own
    overrides: {optim.max_steps: 200}           # dotted keys applied to every run
    variants:                       # named settings (rows of a table), each its own overrides
      - {name: full, overrides: {loss.supervision: full}}
      - {name: no-mono, overrides: {loss.supervision: full, loss.mono_weight: 0}, x: 0.0}
    grid: {loss.supervision: [full, weak_2dof, weak_3dof]}   # cartesian product (x variants)
    seeds: [0, 1, 2]
    splits: [test_same, test_cross]
    max_eval_samples: null
    search: null                    # exhaustive | c2f: evaluate only that search (default: all)
    analyses: [semantics, depth]    # cross/analysis/registry.py names, run per finished run
    analysis_splits: null           # default: splits
    max_analysis_samples: null
    x_key: null                     # a numeric grid key (or the knob the variants' x measure)

Settings: each variant (or one unnamed setting when there are none) combined with each grid
point; overrides apply in the order experiment < variant < grid, and a grid key may not also
be set by a variant. A setting's name (its run folder) is `<variant>_<leaf>=<value>...`, made
filesystem-safe (lists join with 'x', mappings become a short hash). Keys starting with
`scenario.` change the dataset's scenario instead of the training config (e.g.
`scenario.transients.probability: [0.0, 0.5, 1.0]`): every distinct scenario override is its
own dataset, validated with the Scenario schema and generated once.

A dataset from a scenario lives in DIR/datasets/<name>-<key> (or a shared `--datasets`
folder), key = sha256 of (scenario text, limit, seed, scenario overrides if any) [:12]: an
existing complete folder with that key is reused, a partial one resumed. `{leaf}` in a
train_config path is filled from the setting's (or the experiment's) override whose dotted
key ends in `leaf`. Every run is DIR/runs/<dataset>/<setting>-seed<k>; it is done when
`done.json` is there (then not trained or evaluated again), otherwise trained (resumed from
its latest.pt) and evaluated on every split; then each analysis runs on each analysis split
unless RUN/analysis/<name>-<split>.json is there (same max_samples and checkpoint). With
`--reuse-runs OTHER_DIR...`, a run that would train exactly as a finished run there (same
training config and dataset, cross/experiments/reuse.py) adopts that run's checkpoints instead of
training; it is then evaluated and analysed here. Wall times (train_s summed over resumed
sessions, eval_s, analysis_s) go to RUN/timing.json and done.json. Outputs: DIR/results.json
(one row per run + the plan), DIR/results.md (cross/experiments/results.py) and DIR/plots/*.png.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import string
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import Field, model_validator
from tqdm import tqdm

from simworld.config import ConfigError, StrictModel, apply_overrides, load_config, load_yaml
from simworld.executors import check_executor, ray_session
from simworld.generate import generate
from simworld.scenario import SPLITS, Scenario

from cross.analysis.registry import ANALYSES, analyze, available
from cross.experiments.results import write_knob_plots, write_plots, write_results_md
from cross.experiments.reuse import adopt_run, find_same_training, index_finished_runs
from cross.train.config import TrainConfig, config_from_json, same_training
from cross.train.run_folder import evaluate_run
from cross.train.trainer import train

ROOT = Path(__file__).resolve().parents[1]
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


def _leaf(key: str) -> str:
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
    return "_".join(f"{_leaf(k)}={value_token(v)}" for k, v in setting.items()) or "default"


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
    return ", ".join(f"{_leaf(k)}={value_token(v)}" for k, v in grid.items() if k != skip)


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


# ---------------------------------------------------------------------------------------------
# datasets


def resolve_path(p: str) -> Path:
    path = Path(p)
    if path.is_absolute() or path.exists():
        return path
    return ROOT / path


def dataset_key(entry: DatasetEntry, scenario_overrides: dict | None = None) -> str:
    text = resolve_path(entry.scenario).read_text()
    blob = {"scenario": text, "limit": entry.limit, "seed": entry.seed}
    if scenario_overrides:   # none: the key datasets had before overrides existed
        blob["scenario_overrides"] = scenario_overrides
    return hashlib.sha256(json.dumps(blob, sort_keys=bool(scenario_overrides))
                          .encode()).hexdigest()[:12]


def _load_in_context(model, path: Path, overrides: dict | None, context: str):
    """load_config with the experiment's context (file, dataset, setting) before its sentence."""
    try:
        return load_config(model, path, overrides)
    except ConfigError as e:
        raise ConfigError(f"{context}: {str(e).rstrip('.')}.") from None


@dataclass
class DatasetPlan:
    entry: DatasetEntry
    scenario_overrides: dict
    key: Optional[str]          # None for an existing folder (path:)
    root: Path

    @property
    def label(self) -> str:
        return self.root.name


def validate_scenario(entry: DatasetEntry, overrides: dict, source: str):
    """The entry's Scenario with `overrides` applied (ConfigError naming the key otherwise)."""
    scen = resolve_path(entry.scenario)
    if not scen.is_file():
        raise ConfigError(f"{source}: scenario '{entry.scenario}' of dataset '{entry.name}' "
                          f"not found.")
    if overrides:
        return _load_in_context(Scenario, scen, overrides,
                                f"{source}: scenario override of dataset '{entry.name}'")
    return load_config(Scenario, scen)


def prepare_dataset(plan: DatasetPlan, workers: int, progress: bool) -> Path:
    entry = plan.entry
    if entry.path is not None:
        root = resolve_path(entry.path)
        if not (root / "dataset.json").is_file():
            raise ConfigError(f"{root}: dataset '{entry.name}' is not a finished simworld "
                              f"dataset (no dataset.json).")
        return root
    root = plan.root
    if (root / "dataset.json").is_file():
        return root
    scen = resolve_path(entry.scenario)
    if plan.scenario_overrides:
        root.parent.mkdir(parents=True, exist_ok=True)
        scen_out = root.parent / f"{root.name}.scenario.yaml"
        doc = apply_overrides(load_yaml(scen), plan.scenario_overrides, str(scen))
        scen_out.write_text(f"# {entry.scenario} with the experiment's scenario overrides "
                            f"{json.dumps(plan.scenario_overrides, sort_keys=True)}\n"
                            + yaml.safe_dump(doc, sort_keys=False))
        scen = scen_out
    generate(scen, root, workers=workers, resume=root.exists(), limit=entry.limit,
             seed=entry.seed, progress=progress)
    return root


# ---------------------------------------------------------------------------------------------
# runs and the plan


def _template_fields(template: str) -> list[str]:
    return [f for _, f, _, _ in string.Formatter().parse(template) if f]


def run_config(exp: ExperimentConfig, entry: DatasetEntry, setting, seed: int,
               cache_dir: Path, source: str = "experiment"):
    """(TrainConfig, train config path) of one run; `setting` is a Setting or a grid dict."""
    overrides = setting.train_overrides if isinstance(setting, Setting) else dict(setting)
    name = setting.name if isinstance(setting, Setting) else setting_name(setting)
    template = entry.train_config or exp.train_config
    leaves = {_leaf(k): v for k, v in exp.overrides.items()}
    leaves.update({_leaf(k): v for k, v in overrides.items()})
    missing = [f for f in _template_fields(template) if f not in leaves]
    if missing:
        raise ConfigError(f"{source}: train_config '{template}' of dataset '{entry.name}' needs "
                          f"'{{{missing[0]}}}', which setting '{name}' does not set.")
    path = resolve_path(template.format(**leaves))
    if not path.is_file():
        raise ConfigError(f"{source}: train config {path} of setting '{name}' not found.")
    merged = {k: v for k, v in exp.overrides.items() if not k.startswith(SCENARIO_PREFIX)}
    merged.update(overrides)
    merged["seed"] = seed
    merged["data.cache_dir"] = str(cache_dir)
    return _load_in_context(TrainConfig, path, merged,
                            f"{source}: setting '{name}' of dataset '{entry.name}'"), path


@dataclass
class RunPlan:
    dataset: DatasetPlan
    setting: Setting
    seed: int
    run_dir: Path
    config: Any                 # TrainConfig
    config_path: Path

    @property
    def name(self) -> str:
        return f"{self.dataset.entry.name}/{self.setting.name}-seed{self.seed}"

    @property
    def done(self) -> bool:
        return (self.run_dir / "done.json").is_file()


@dataclass
class ExperimentPlan:
    exp: ExperimentConfig
    source: Path
    out: Path
    settings: list[Setting]
    datasets: list[DatasetPlan]
    runs: list[RunPlan] = field(default_factory=list)

    @property
    def analysis_splits(self) -> list[str]:
        return list(self.exp.analysis_splits or self.exp.splits)


def plan_experiment(path: str | Path, out: str | Path,
                    datasets_dir: str | Path | None = None) -> ExperimentPlan:
    """Validate the experiment and every run's config (no training, no generation).

    `datasets_dir` (default DIR/datasets) holds the generated datasets; experiments may share
    one (names carry the content key), run one after the other then."""
    path, out = Path(path), Path(out)
    ds_dir = Path(datasets_dir) if datasets_dir is not None else out / "datasets"
    exp = load_config(ExperimentConfig, path)
    src = str(path)
    settings = settings_of(exp)
    names = [s.name for s in settings]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"{src}: two settings share the folder name '{dup}'; give the "
                          f"variants distinct names.")
    base_scen = {k[len(SCENARIO_PREFIX):]: v for k, v in exp.overrides.items()
                 if k.startswith(SCENARIO_PREFIX)}
    plan = ExperimentPlan(exp, path, out, settings, [])
    ds_index: dict[tuple, DatasetPlan] = {}
    for entry in exp.datasets:
        for s in settings:
            scen_ov = dict(base_scen, **s.scenario_overrides)
            if entry.path is not None and scen_ov:
                raise ConfigError(f"{src}: dataset '{entry.name}' is an existing folder "
                                  f"(path:), so setting '{s.name}' cannot override its "
                                  f"scenario ('{SCENARIO_PREFIX}{next(iter(scen_ov))}').")
            k = (entry.name, json.dumps(scen_ov, sort_keys=True, default=str))
            if k not in ds_index:
                if entry.scenario is not None:
                    scenario = validate_scenario(entry, scen_ov, src)
                    key = dataset_key(entry, scen_ov)
                    root = ds_dir / f"{entry.name}-{key}"
                    for sp in list(exp.splits) + list(exp.analysis_splits or []):
                        if sp not in SPLITS:
                            raise ConfigError(f"{src}: split '{sp}' is not a scenario split "
                                              f"({', '.join(SPLITS)}).")
                        if getattr(scenario.splits, sp) == 0:
                            raise ConfigError(f"{src}: split '{sp}' has no samples in the "
                                              f"scenario of dataset '{entry.name}'.")
                else:
                    key, root = None, resolve_path(entry.path)
                ds_index[k] = DatasetPlan(entry, scen_ov, key, root)
                plan.datasets.append(ds_index[k])
            dsp = ds_index[k]
            for seed in exp.seeds:
                cfg, cfg_path = run_config(exp, entry, s, seed, out / "cache", src)
                if exp.search is not None and not any(e.search == exp.search
                                                      for e in cfg.eval.settings):
                    raise ConfigError(f"{src}: search '{exp.search}' but setting '{s.name}' "
                                      f"lists no '{exp.search}' evaluation setting "
                                      f"(eval.settings).")
                run_dir = out / "runs" / entry.name / f"{s.name}-seed{seed}"
                plan.runs.append(RunPlan(dsp, s, seed, run_dir, cfg, cfg_path))
    return plan


def _schedule(cfg) -> str:
    return f"{cfg.optim.max_steps} steps" if cfg.optim.max_steps else f"{cfg.optim.epochs} epochs"


def describe_plan(plan: ExperimentPlan, finished: list = ()) -> str:
    """The run list of `cross experiment --dry-run` (which runs exist, which are done, which
    would be adopted from `finished`, see cross/experiments/reuse.py)."""
    exp = plan.exp
    fps = {id(d): json.loads((d.root / "dataset.json").read_text()).get("fingerprint")
           for d in plan.datasets if (d.root / "dataset.json").is_file()}
    donors = {id(r): None if r.done else _donor(r, fps.get(id(r.dataset)), finished)
              for r in plan.runs}
    done = sum(r.done for r in plan.runs)
    todo = [r for r in plan.runs if not r.done and donors[id(r)] is None]
    steps = sum(r.config.optim.max_steps or 0 for r in todo)
    lines = [f"experiment {exp.name} ({plan.source}): {len(plan.runs)} runs = "
             f"{len(plan.settings)} settings x {len(exp.seeds)} seeds x {len(exp.datasets)} "
             f"datasets; {done} done, {len(plan.runs) - done - len(todo)} to reuse, "
             f"{len(todo)} to train ({steps} training steps)"]
    for d in plan.datasets:
        state = "ready" if (d.root / "dataset.json").is_file() else "to generate"
        src = d.entry.path or f"{d.entry.scenario} limit {d.entry.limit}"
        ov = ", ".join(f"{k}={value_token(v)}" for k, v in d.scenario_overrides.items())
        ov = f" scenario {ov}" if ov else ""
        lines.append(f"  dataset {d.root} ({src}{ov}): {state}")
    for r in plan.runs:
        donor = donors[id(r)]
        reuse = f", reuses {donor.run_dir}" if donor is not None else ""
        lines.append(f"  {'done' if r.done else 'todo'}  {r.name}  ({r.config_path.name}, "
                     f"{r.config.loss.supervision}, {_schedule(r.config)}{reuse})")
    extra = []
    if exp.analyses:
        extra.append(f"analyses {', '.join(exp.analyses)} on {', '.join(plan.analysis_splits)}")
    extra.append(f"evaluation on {', '.join(exp.splits)}"
                 + (f" ({exp.search} only)" if exp.search else ""))
    lines.append("  " + "; ".join(extra))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# running


def _atomic_json(path: Path, doc) -> None:
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, path)


def _read_json(path: Path, default):
    return json.loads(path.read_text()) if path.is_file() else default


def _rel(p: Path, base: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(Path(base).resolve()))
    except ValueError:
        return str(p)


def _settings_record(cfg) -> list[dict]:
    return [s.model_dump(mode="json") for s in cfg.eval.settings]


def _eval_spec(exp: ExperimentConfig, cfg) -> dict:
    """What a finished run's metrics depend on beyond its training (re-evaluated on change)."""
    return {"search": exp.search, "max_eval_samples": exp.max_eval_samples,
            "settings": _settings_record(cfg)}


def _recorded_eval(state: dict, run_dir: Path) -> dict | None:
    """done.json's evaluation record; records written before they held the settings get the
    ones of the config the run was evaluated with."""
    rec = state.get("eval")
    if rec is not None and "settings" not in rec and (run_dir / "config.json").is_file():
        cfg = config_from_json((run_dir / "config.json").read_text(), str(run_dir))
        rec = dict(rec, settings=_settings_record(cfg))
    return rec


def _donor(r: RunPlan, fp: str | None, finished: list):
    """The finished run `r` would adopt (cross/experiments/reuse.py); none once `r` has trained itself."""
    if (r.run_dir / "latest.pt").is_file():
        return None
    return find_same_training(r.config, fp, list(finished))


def _check_finished(r: RunPlan, root: Path, fp: str | None, state: dict) -> None:
    """A finished run is reused only if it was trained with this config on this dataset."""
    cfg_path = r.run_dir / "config.json"
    if cfg_path.is_file():
        if not same_training(config_from_json(cfg_path.read_text(), str(cfg_path)), r.config):
            raise ConfigError(f"{r.run_dir}: finished with another training config than the "
                              "experiment now gives; remove the run folder to retrain it.")
    for sp, m in state["metrics"].items():
        if m.get("dataset_fingerprint") not in (None, fp):
            raise ConfigError(f"{r.run_dir}: evaluated on another dataset than {root} "
                              f"(split {sp}: fingerprint differs); remove the run folder.")


def _execute(plan: ExperimentPlan, r: RunPlan, root: Path, fp: str | None,
             progress: bool, finished: list) -> dict:
    """Train (or adopt an equal finished run from `finished`) + evaluate (unless done) +
    analyses (unless saved) of one run; its results row."""
    exp = plan.exp
    done, timing_path = r.run_dir / "done.json", r.run_dir / "timing.json"
    r.run_dir.mkdir(parents=True, exist_ok=True)
    timing = _read_json(timing_path, {"train_s": 0.0, "eval_s": 0.0, "analysis_s": 0.0})
    spec = _eval_spec(exp, r.config)

    def evaluate(sp: str) -> dict:   # the experiment's settings, also for an adopted run
        return evaluate_run(r.run_dir, root, sp, settings=r.config.eval.settings,
                            max_samples=exp.max_eval_samples, search=exp.search,
                            progress=progress)

    if not done.is_file():
        donor = _donor(r, fp, finished)
        t0 = time.perf_counter()
        if donor is not None:   # recorded first: a crash after the copy keeps the record
            timing["reused_from"] = str(donor.run_dir)
            _atomic_json(timing_path, timing)
            adopt_run(donor, r.config, r.run_dir, root)
        else:
            train(r.config, root, r.run_dir, resume=r.run_dir.is_dir(),
                  progress=progress)
            timing["train_s"] = timing.get("train_s", 0.0) + time.perf_counter() - t0
        _atomic_json(timing_path, timing)
        t0 = time.perf_counter()
        metrics = {sp: evaluate(sp) for sp in exp.splits}
        timing["eval_s"] = time.perf_counter() - t0
        _atomic_json(timing_path, timing)
        _atomic_json(done, {"name": r.name, "metrics": metrics, "time": timing, "eval": spec})
    state = json.loads(done.read_text())
    _check_finished(r, root, fp, state)
    stale = _recorded_eval(state, r.run_dir) not in (None, spec)   # None: no record yet
    missing = [sp for sp in exp.splits if stale or sp not in state["metrics"]]
    if missing:   # a split added (or the evaluation changed) after the run finished
        t0 = time.perf_counter()
        for sp in missing:
            state["metrics"][sp] = evaluate(sp)
        timing["eval_s"] = timing.get("eval_s", 0.0) + time.perf_counter() - t0
        state.update(eval=spec, time=timing)
        _atomic_json(done, state)
    analyses: dict = {}
    for name in exp.analyses:
        for sp in plan.analysis_splits:
            doc = analyze(name, r.run_dir, root, sp, r.run_dir / "analysis",
                          max_samples=exp.max_analysis_samples, progress=progress,
                          skip_existing=True)
            analyses.setdefault(name, {})[sp] = {k: doc.get(k) for k in
                                                 ("rows", "figures", "notes", "time_s")}
    a_s = sum(d["time_s"] or 0.0 for per in analyses.values() for d in per.values())
    t = dict(state.get("time") or timing)
    if exp.analyses and t.get("analysis_s") != a_s:
        t["analysis_s"] = timing["analysis_s"] = a_s
        _atomic_json(timing_path, timing)
        _atomic_json(done, dict(state, time=t))
    s = r.setting
    return {"name": r.name, "dataset": r.dataset.entry.name, "settings": s.overrides,
            "variant": s.variant, "label": s.label, "setting": s.name, "group": s.group,
            "x": s.x, "seed": r.seed, "dataset_key": r.dataset.key,
            "scenario_overrides": r.dataset.scenario_overrides,
            "dataset_fingerprint": fp, "run_dir": str(r.run_dir),
            "run_rel": _rel(r.run_dir, plan.out), "metrics": state["metrics"],
            "reused_from": timing.get("reused_from"),
            "time": {k: float(t.get(k) or 0.0) for k in ("train_s", "eval_s", "analysis_s")},
            "analyses": analyses}


def _command(plan: ExperimentPlan) -> str:
    ds = plan.out / "datasets"
    shared = {d.root.parent for d in plan.datasets if d.key is not None} - {ds}
    extra = f" --datasets {next(iter(shared))}" if shared else ""
    return f"cross experiment {_rel(plan.source, ROOT)} --out {plan.out}{extra}"


RUN_EXECUTORS = ("local", "ray")


def _execute_task(plan: ExperimentPlan, r: RunPlan, root: Path, fp: str | None,
                  finished: list) -> dict:
    """The body of one run's Ray task: exactly what the local loop does for it."""
    return _execute(plan, r, root, fp, False, finished)


def _execute_on_ray(plan: ExperimentPlan, jobs: list, finished: list, address: str | None,
                    progress: bool) -> list[dict]:
    """Every (run, dataset root, fingerprint) of `jobs` as a Ray task asking for the run's
    threads as CPUs (and a GPU when its device is cuda, or auto on a cluster with GPUs); rows
    in plan order. A run's folder is its only output, so its bytes are a local run's; a failed
    task ends the experiment with its error, and rerunning resumes (done runs are skipped)."""
    with ray_session(address) as ray:
        task = ray.remote(max_retries=0)(_execute_task)
        plan_ref, finished_ref = ray.put(plan), ray.put(finished)
        gpus = ray.cluster_resources().get("GPU", 0) > 0
        refs = []
        for r, root, fp in jobs:
            cuda = r.config.device == "cuda" or (r.config.device == "auto" and gpus)
            refs.append(task.options(num_cpus=r.config.threads or 1, num_gpus=1 if cuda else 0)
                        .remote(plan_ref, r, root, fp, finished_ref))
        bar = tqdm(total=len(refs), desc="runs (ray)", unit="run", disable=not progress)
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                ray.get(ready[0])          # raises the task's error at once
                bar.update(1)
        finally:
            bar.close()
        return ray.get(refs)


def run_experiment(path: str | Path, out: str | Path, *, workers: int = 1,
                   progress: bool = True, datasets_dir: str | Path | None = None,
                   reuse_runs: list[str | Path] = (), executor: str = "local",
                   ray_address: str | None = None) -> Path:
    """Run (or resume) experiment `path` into `out`; `reuse_runs`: experiment folders whose
    finished runs are adopted where a run here would train identically (cross/experiments/reuse.py);
    `executor`: 'local' (one run after another here) or 'ray' (every run a Ray task on the
    cluster `ray_address` / RAY_ADDRESS, or a local Ray instance; `out` must then be a path
    every node sees). Datasets are prepared here first either way."""
    if executor not in RUN_EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(RUN_EXECUTORS)}, got "
                          f"{executor!r}.")
    if executor == "ray":
        check_executor("ray")
    t_start = time.perf_counter()
    plan = plan_experiment(path, out, datasets_dir)   # every run's config validated first
    finished = index_finished_runs(list(reuse_runs))
    exp, out = plan.exp, plan.out
    for a in exp.analyses:
        if not available(a):
            raise ConfigError(f"{path}: analysis '{a}' is not installed "
                              f"(cross/analysis/{a}.py is missing).")
    out.mkdir(parents=True, exist_ok=True)
    prev = out / "results.json"
    if prev.is_file():   # until this invocation finishes, the folder holds an unfinished result
        _atomic_json(prev, dict(_read_json(prev, {}), complete=False, n_planned=len(plan.runs)))
    rows, datasets, jobs = [], [], []
    for d in plan.datasets:
        t0 = time.perf_counter()
        root = prepare_dataset(d, workers, progress)
        fp = json.loads((root / "dataset.json").read_text()).get("fingerprint")
        datasets.append({"name": d.entry.name, "folder": _rel(root, out), "key": d.key,
                         "scenario": d.entry.scenario, "path": d.entry.path,
                         "limit": d.entry.limit, "seed": d.entry.seed,
                         "scenario_overrides": d.scenario_overrides, "fingerprint": fp,
                         "prepare_s": time.perf_counter() - t0})
        for r in plan.runs:
            if r.dataset is d and executor == "ray":
                jobs.append((r, root, fp))
            elif r.dataset is d:
                rows.append(_execute(plan, r, root, fp, progress, finished))
    if jobs:
        rows = _execute_on_ray(plan, jobs, finished, ray_address, progress)
    runs_s = sum(sum(r["time"].values()) for r in rows)
    doc = {"experiment": exp.name, "experiment_file": _rel(plan.source, ROOT),
           "command": _command(plan), "seeds": list(exp.seeds), "splits": list(exp.splits),
           "search": exp.search, "analyses": list(exp.analyses),
           "analysis_splits": plan.analysis_splits if exp.analyses else [],
           "x_key": exp.x_key,
           "settings": [{"name": s.name, "label": s.label, "variant": s.variant,
                         "overrides": s.overrides, "x": s.x} for s in plan.settings],
           "datasets": datasets, "n_planned": len(plan.runs),
           "complete": len(rows) == len(plan.runs),
           "time": {"runs_s": runs_s, "invocation_s": time.perf_counter() - t_start},
           "rows": rows}
    _atomic_json(out / "results.json", doc)
    write_plots(rows, out / "plots")
    if exp.x_key is not None:
        write_knob_plots(rows, out / "plots", exp.x_key)
    write_results_md(doc, out / "results.md")
    return out
