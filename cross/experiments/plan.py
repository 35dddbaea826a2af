"""An experiment's plan: its datasets (generated once, keyed by scenario and overrides), every
run's validated config and folder, `--dry-run`'s description."""

from __future__ import annotations

import hashlib
import json
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import yaml

from simworld.config import ConfigError, apply_overrides, load_config, load_yaml
from simworld.generate import generate
from simworld.paths import ROOT
from simworld.scenario import SPLITS, assets_dirs_from, load_scenario

from cross.experiments.config import (
    SCENARIO_PREFIX, DatasetEntry, ExperimentConfig, Setting, leaf, setting_name, settings_of,
    value_token,
)
from cross.experiments.reuse import find_same_training
from cross.train.config import TrainConfig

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
    try:
        return load_scenario(scen, overrides=overrides or None)
    except ConfigError as e:
        if not overrides:
            raise
        raise ConfigError(f"{source}: scenario override of dataset '{entry.name}': "
                          f"{str(e).rstrip('.')}.") from None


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
        # the copy lives elsewhere: its towns' relative assets_dir resolved against the original
        doc = assets_dirs_from(apply_overrides(load_yaml(scen), plan.scenario_overrides,
                                               str(scen)), scen.resolve().parent)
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
    leaves = {leaf(k): v for k, v in exp.overrides.items()}
    leaves.update({leaf(k): v for k, v in overrides.items()})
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
                    datasets_dir: str | Path | None = None, *,
                    seeds: Sequence[int] | None = None,
                    settings: Sequence[str] | None = None,
                    dataset_names: Sequence[str] | None = None) -> ExperimentPlan:
    """Validate the experiment and every run's config (no training, no generation).

    `datasets_dir` (default DIR/datasets) holds the generated datasets; experiments may share
    one (names carry the content key), run one after the other then. `seeds` / `settings`
    (setting folder names) / `dataset_names` (the file's `datasets[].name`): plan only those
    of the file's runs, so one experiment can be split over sessions or machines (one folder
    per part) and its full run adopts the parts with `--reuse-runs`."""
    path, out = Path(path), Path(out)
    ds_dir = Path(datasets_dir) if datasets_dir is not None else out / "datasets"
    exp = load_config(ExperimentConfig, path)
    src = str(path)
    all_settings = settings_of(exp)
    names = [s.name for s in all_settings]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"{src}: two settings share the folder name '{dup}'; give the "
                          f"variants distinct names.")
    if seeds is not None:
        bad = [s for s in seeds if s not in exp.seeds]
        if bad or not seeds or len(set(seeds)) != len(seeds):
            raise ConfigError(f"{src}: --seeds {' '.join(map(str, seeds))} must be distinct "
                              f"seeds of the file's seeds {list(exp.seeds)}.")
        exp = exp.model_copy(update={"seeds": [s for s in exp.seeds if s in seeds]})
    if settings is not None:
        bad = [n for n in settings if n not in names]
        if bad or not settings:
            raise ConfigError(f"{src}: --settings {' '.join(settings)}: unknown setting "
                              f"{', '.join(repr(n) for n in bad) or '(none given)'}; the file's "
                              f"settings are {', '.join(names)}.")
    if dataset_names is not None:
        known = [d.name for d in exp.datasets]
        bad = [n for n in dataset_names if n not in known]
        if bad or not dataset_names or len(set(dataset_names)) != len(dataset_names):
            raise ConfigError(f"{src}: --dataset-names {' '.join(dataset_names)} must be "
                              f"distinct dataset names of the file's datasets "
                              f"({', '.join(known)}).")
        exp = exp.model_copy(update={"datasets": [d for d in exp.datasets
                                                  if d.name in dataset_names]})
    settings = [s for s in all_settings if settings is None or s.name in settings]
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


def donor_of(r: RunPlan, fp: str | None, finished: list):
    """The finished run `r` would adopt (cross/experiments/reuse.py); none once `r` has trained itself."""
    if (r.run_dir / "latest.pt").is_file():
        return None
    return find_same_training(r.config, fp, list(finished))


def _schedule(cfg) -> str:
    return f"{cfg.optim.max_steps} steps" if cfg.optim.max_steps else f"{cfg.optim.epochs} epochs"


def describe_plan(plan: ExperimentPlan, finished: list = ()) -> str:
    """The run list of `cross experiment --dry-run` (which runs exist, which are done, which
    would be adopted from `finished`, see cross/experiments/reuse.py)."""
    exp = plan.exp
    fps = {id(d): json.loads((d.root / "dataset.json").read_text()).get("fingerprint")
           for d in plan.datasets if (d.root / "dataset.json").is_file()}
    donors = {id(r): None if r.done else donor_of(r, fps.get(id(r.dataset)), finished)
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


