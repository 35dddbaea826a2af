"""`cross experiment EXPERIMENT --out DIR`: a grid of train / eval runs and one comparison.

Experiment YAML (scenarios/experiments/*.yaml; validated strictly):

    name: supervision
    datasets:                       # each generated once, or an existing folder (path:)
      - {name: vigor, scenario: scenarios/vigor-like.yaml, limit: 400,
         train_config: "scenarios/train/vigor-{supervision}.yaml"}
    train_config: scenarios/train/tiny.yaml     # default for datasets without their own
    overrides: {optim.max_steps: 200}           # dotted keys applied to every run
    grid: {loss.supervision: [full, weak_2dof, weak_3dof]}   # cartesian product
    seeds: [0, 1, 2]
    splits: [test_same, test_cross]
    max_eval_samples: null
    search: null                    # exhaustive | c2f: evaluate only that search (default: all)

A dataset from a scenario lives in DIR/datasets/<name>-<key>, key = sha256 of (scenario
text, limit, seed) [:12]: an existing complete folder with that key is reused, a partial one
resumed. `{leaf}` in a train_config path is filled from the grid value whose dotted key ends
in `leaf`. Every run is DIR/runs/<dataset>/<setting>-seed<k>; it is done when `done.json` is
there (then skipped), otherwise trained (resumed from its latest.pt) and evaluated on every
split. Outputs: DIR/results.json (one row per run), DIR/results.md (mean ± std over seeds
per setting, with whether differences exceed the spread) and DIR/plots/*.png (error CDFs).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
from pathlib import Path
from typing import Any, Literal, Optional

from pydantic import Field, model_validator

from simworld.config import ConfigError, StrictModel, load_config

ROOT = Path(__file__).resolve().parents[1]


class DatasetEntry(StrictModel):
    name: str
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


class ExperimentConfig(StrictModel):
    name: str
    datasets: list[DatasetEntry] = Field(min_length=1)
    train_config: Optional[str] = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1)
    splits: list[str] = Field(default_factory=lambda: ["test_same"], min_length=1)
    max_eval_samples: Optional[int] = Field(None, ge=1)
    search: Optional[Literal["exhaustive", "c2f"]] = None

    @model_validator(mode="after")
    def _configs(self) -> "ExperimentConfig":
        for d in self.datasets:
            if d.train_config is None and self.train_config is None:
                raise ValueError(f"dataset '{d.name}' has no train_config and the experiment "
                                 "gives none")
        for k, v in self.grid.items():
            if not v:
                raise ValueError(f"grid '{k}' lists no values")
        return self


def resolve_path(p: str) -> Path:
    path = Path(p)
    if path.is_absolute() or path.exists():
        return path
    return ROOT / path


def dataset_key(entry: DatasetEntry) -> str:
    text = resolve_path(entry.scenario).read_text()
    blob = json.dumps({"scenario": text, "limit": entry.limit, "seed": entry.seed})
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def prepare_dataset(entry: DatasetEntry, out: Path, workers: int, progress: bool) -> Path:
    if entry.path is not None:
        root = resolve_path(entry.path)
        if not (root / "dataset.json").is_file():
            raise ConfigError(f"{root}: dataset '{entry.name}' is not a finished simworld "
                              f"dataset (no dataset.json).")
        return root
    scen = resolve_path(entry.scenario)
    if not scen.is_file():
        raise ConfigError(f"{scen}: scenario of dataset '{entry.name}' not found.")
    root = out / "datasets" / f"{entry.name}-{dataset_key(entry)}"
    if (root / "dataset.json").is_file():
        return root
    from simworld.generate import generate
    generate(scen, root, workers=workers, resume=root.exists(), limit=entry.limit,
             seed=entry.seed, progress=progress)
    return root


def _leaf(key: str) -> str:
    return key.split(".")[-1]


def setting_name(setting: dict) -> str:
    return "_".join(f"{_leaf(k)}={v}" for k, v in setting.items()) or "default"


def grid_settings(exp: ExperimentConfig) -> list[dict]:
    keys = list(exp.grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(exp.grid[k] for k in keys))]


def run_config(exp: ExperimentConfig, entry: DatasetEntry, setting: dict, seed: int,
               cache_dir: Path):
    from .train.config import TrainConfig
    template = entry.train_config or exp.train_config
    path = resolve_path(template.format(**{_leaf(k): v for k, v in setting.items()}))
    overrides = dict(exp.overrides)
    overrides.update(setting)
    overrides["seed"] = seed
    overrides["data.cache_dir"] = str(cache_dir)
    return load_config(TrainConfig, path, overrides), path


def _atomic_json(path: Path, doc) -> None:
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, path)


def run_experiment(path: str | Path, out: str | Path, *, workers: int = 1,
                   progress: bool = True) -> Path:
    from .evaluation.runner import evaluate_run
    from .train.trainer import train
    exp = load_config(ExperimentConfig, path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = grid_settings(exp)
    # validate every run's config before any work
    for entry in exp.datasets:
        for s in settings:
            run_config(exp, entry, s, exp.seeds[0], out / "cache")
    rows = []
    for entry in exp.datasets:
        root = prepare_dataset(entry, out, workers, progress)
        fp = json.loads((root / "dataset.json").read_text()).get("fingerprint")
        for s in settings:
            for seed in exp.seeds:
                name = f"{entry.name}/{setting_name(s)}-seed{seed}"
                run_dir = out / "runs" / entry.name / f"{setting_name(s)}-seed{seed}"
                done = run_dir / "done.json"
                if not done.is_file():
                    cfg, _ = run_config(exp, entry, s, seed, out / "cache")
                    train(cfg, root, run_dir, resume=(run_dir / "latest.pt").is_file(),
                          progress=progress)
                    metrics = {sp: evaluate_run(run_dir, root, sp,
                                                max_samples=exp.max_eval_samples,
                                                search=exp.search,
                                                progress=progress) for sp in exp.splits}
                    _atomic_json(done, {"name": name, "metrics": metrics})
                metrics = json.loads(done.read_text())["metrics"]
                rows.append({"name": name, "dataset": entry.name, "settings": s, "seed": seed,
                             "dataset_fingerprint": fp, "run_dir": str(run_dir),
                             "metrics": metrics})
    _atomic_json(out / "results.json", {"experiment": exp.name, "rows": rows})
    from .results import write_plots, write_results_md
    write_results_md(exp.name, rows, out / "results.md")
    write_plots(rows, out / "plots")
    return out
