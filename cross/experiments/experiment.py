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
training; it is then evaluated (unless the donor was evaluated exactly as here: its metrics are
adopted too) and analysed here. Wall times (train_s summed over resumed
sessions, eval_s, analysis_s) go to RUN/timing.json and done.json. Outputs: DIR/results.json
(one row per run + the plan), DIR/results.md (cross/experiments/results.py) and DIR/plots/*.png.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from tqdm import tqdm

from simworld.config import ConfigError
from simworld.dataset.io import atomic_write_text
from simworld.executors import check_executor, ray_session
from simworld.paths import ROOT

from cross.analysis.registry import analyze, available
from cross.experiments.config import ExperimentConfig
from cross.experiments.plan import (
    ExperimentPlan, RunPlan, donor_of, plan_experiment, prepare_dataset,
)
from cross.experiments.record import RunRecord, RunTime
from cross.experiments.results import write_knob_plots, write_plots, write_results_md
from cross.experiments.reuse import adopt_evaluation, adopt_run, index_finished_runs
from cross.models.inference import SEARCH_VERSION
from cross.train.config import config_from_json, same_training
from cross.train.run_folder import evaluate_run
from cross.train.trainer import train

# ---------------------------------------------------------------------------------------------
# running


def _atomic_json(path: Path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=2))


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
    """What a finished run's metrics depend on beyond its training (re-evaluated on change):
    records of an older search code (SEARCH_VERSION, none before 2) are re-evaluated too."""
    return {"search": exp.search, "max_eval_samples": exp.max_eval_samples,
            "settings": _settings_record(cfg), "search_version": SEARCH_VERSION}


def _recorded_eval(state: dict, run_dir: Path) -> dict | None:
    """done.json's evaluation record; records written before they held the settings get the
    ones of the config the run was evaluated with."""
    rec = state.get("eval")
    if rec is not None and "settings" not in rec and (run_dir / "config.json").is_file():
        cfg = config_from_json((run_dir / "config.json").read_text(), str(run_dir))
        rec = dict(rec, settings=_settings_record(cfg))
    return rec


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
             progress: bool, finished: list) -> RunRecord:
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
                            progress=progress, reuse=True)   # a split finished before a stop

    if not done.is_file():
        donor = donor_of(r, fp, finished)
        t0 = time.perf_counter()
        adopted: dict = {}   # test metrics of a donor evaluated as this experiment evaluates
        if donor is not None:   # recorded first: a crash after the copy keeps the record
            timing["reused_from"] = str(donor.run_dir)
            _atomic_json(timing_path, timing)
            adopt_run(donor, r.config, r.run_dir, root)
            adopted = adopt_evaluation(donor.run_dir, r.run_dir, spec, fp, list(exp.splits))
        else:
            train(r.config, root, r.run_dir, resume=r.run_dir.is_dir(),
                  progress=progress)
            timing["train_s"] = timing.get("train_s", 0.0) + time.perf_counter() - t0
        _atomic_json(timing_path, timing)
        t0 = time.perf_counter()
        metrics = {sp: adopted[sp] if sp in adopted else evaluate(sp) for sp in exp.splits}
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
    return RunRecord(
        name=r.name, dataset=r.dataset.entry.name, settings=s.overrides, variant=s.variant,
        label=s.label, setting=s.name, group=s.group, x=s.x, seed=r.seed,
        dataset_key=r.dataset.key, scenario_overrides=r.dataset.scenario_overrides,
        dataset_fingerprint=fp, run_dir=str(r.run_dir), run_rel=_rel(r.run_dir, plan.out),
        metrics=state["metrics"], search_version=(state.get("eval") or {}).get("search_version"),
        reused_from=timing.get("reused_from"),
        time=RunTime.from_json(t),
        analyses=analyses)


def _command(plan: ExperimentPlan, seeds=None, settings=None, no_train: bool = False,
             dataset_names=None) -> str:
    ds = plan.out / "datasets"
    shared = {d.root.parent for d in plan.datasets if d.key is not None} - {ds}
    extra = f" --datasets {next(iter(shared))}" if shared else ""
    if seeds is not None:
        extra += " --seeds " + " ".join(str(s) for s in plan.exp.seeds)
    if settings is not None:
        extra += " --settings " + " ".join(s.name for s in plan.settings)
    if dataset_names is not None:
        extra += " --dataset-names " + " ".join(d.name for d in plan.exp.datasets)
    if no_train:
        extra += " --no-train"
    return f"cross experiment {_rel(plan.source, ROOT)} --out {plan.out}{extra}"


RUN_EXECUTORS = ("local", "ray")


def _execute_task(plan: ExperimentPlan, r: RunPlan, root: Path, fp: str | None,
                  finished: list) -> dict:
    """The body of one run's Ray task: exactly what the local loop does for it."""
    return _execute(plan, r, root, fp, False, finished)


def _execute_on_ray(plan: ExperimentPlan, jobs: list, finished: list, address: str | None,
                    progress: bool) -> list[RunRecord]:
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
                   ray_address: str | None = None, seeds: list[int] | None = None,
                   settings: list[str] | None = None, no_train: bool = False,
                   dataset_names: list[str] | None = None) -> Path:
    """Run (or resume) experiment `path` into `out`; `reuse_runs`: experiment folders whose
    finished runs are adopted where a run here would train identically (cross/experiments/reuse.py);
    `executor`: 'local' (one run after another here) or 'ray' (every run a Ray task on the
    cluster `ray_address` / RAY_ADDRESS, or a local Ray instance; `out` must then be a path
    every node sees). Datasets are prepared here first either way. `seeds` / `settings` /
    `dataset_names`: run only those of the file's runs (cross/experiments/plan.py's
    `plan_experiment`). `no_train`: leave out every run that would have to train (neither
    finished here nor adoptable from `reuse_runs`); the others are evaluated and analysed as
    usual and the document names the ones left out, so a long experiment can be summarised
    while its runs still train."""
    if executor not in RUN_EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(RUN_EXECUTORS)}, got "
                          f"{executor!r}.")
    if executor == "ray":
        check_executor("ray")
    t_start = time.perf_counter()
    plan = plan_experiment(path, out, datasets_dir, seeds=seeds, settings=settings,
                           dataset_names=dataset_names)   # every run's config validated first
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
    rows, datasets, jobs, not_trained = [], [], [], []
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
            if r.dataset is not d:
                continue
            if no_train and not r.done and donor_of(r, fp, finished) is None:
                not_trained.append(r.name)
            elif executor == "ray":
                jobs.append((r, root, fp))
            else:
                rows.append(_execute(plan, r, root, fp, progress, finished))
    if jobs:
        rows = _execute_on_ray(plan, jobs, finished, ray_address, progress)
    runs_s = sum(r.time.train_s + r.time.eval_s + r.time.analysis_s for r in rows)
    planned = len(plan.runs) - len(not_trained)
    doc = {"experiment": exp.name, "experiment_file": _rel(plan.source, ROOT),
           "command": _command(plan, seeds, settings, no_train, dataset_names),
           "seeds": list(exp.seeds),
           "splits": list(exp.splits),
           "search": exp.search, "analyses": list(exp.analyses),
           "analysis_splits": plan.analysis_splits if exp.analyses else [],
           "x_key": exp.x_key,
           "settings": [{"name": s.name, "label": s.label, "variant": s.variant,
                         "overrides": s.overrides, "x": s.x} for s in plan.settings],
           "datasets": datasets, "n_planned": planned, "complete": len(rows) == planned,
           "not_trained": not_trained,
           "time": {"runs_s": runs_s, "invocation_s": time.perf_counter() - t_start},
           "rows": [r.to_json() for r in rows]}
    _atomic_json(out / "results.json", doc)
    write_plots(rows, out / "plots")
    if exp.x_key is not None:
        write_knob_plots(rows, out / "plots", exp.x_key)
    write_results_md(doc, out / "results.md")
    return out
