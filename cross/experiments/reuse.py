"""`cross experiment --reuse-runs DIR`: adopt finished runs of other experiments.

Training is deterministic (cross/train/trainer.py), so a run whose training config equals one
already trained elsewhere, on the same dataset, would come out bit-identical. Instead of
training it again, its checkpoints and logs are copied into the new run folder, with the new
config written into them (its cache folder and test evaluation settings), and the run is
then evaluated and analysed there like any other. "Equal" is `same_training` (the config
without where caches live and which test settings it is evaluated under) plus the same
optim.max_steps, and the donor must be finished (done.json, and its latest.pt at the step its
schedule ends) on a dataset with the same fingerprint. The adopted run's run.json names its
donor (`reused_from`). A donor folder whose config no longer validates is skipped (warned).
Where the donor was evaluated exactly as this experiment evaluates (`adopt_evaluation`), its
test metrics are adopted too; otherwise the adopted run is evaluated here. Its analysis
documents are copied as well: each records its inputs (checkpoint step, evaluation settings,
dataset, max samples), so `analyze(skip_existing=True)` reuses one only where they still hold.
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from simworld.config import ConfigError

from cross.train import checkpoint as ckpt
from cross.train.config import TrainConfig, config_from_json, same_training

LOGS = ("train_log.jsonl", "val_log.jsonl")


@dataclass(frozen=True)
class FinishedRun:
    run_dir: Path
    config: TrainConfig
    dataset_fingerprint: str | None
    schedule_steps: int | None


def index_finished_runs(experiment_dirs: list[str | Path]) -> list[FinishedRun]:
    """Every finished run (done.json + latest.pt) under DIR/runs/<dataset>/<run> of each DIR."""
    runs = []
    for d in map(Path, experiment_dirs):
        if not (d / "runs").is_dir():
            raise ConfigError(f"--reuse-runs {d}: not an experiment folder (no runs/ in it).")
        for cfg_path in sorted((d / "runs").glob("*/*/config.json")):
            run = cfg_path.parent
            if not ((run / "done.json").is_file() and (run / ckpt.LATEST).is_file()
                    and (run / "run.json").is_file()):
                continue
            info = json.loads((run / "run.json").read_text())
            try:
                cfg = config_from_json(cfg_path.read_text(), str(cfg_path))
            except ConfigError as e:   # written by an older version: not comparable
                print(f"--reuse-runs: skipping {run} ({e})", file=sys.stderr)
                continue
            runs.append(FinishedRun(run.resolve(), cfg, info.get("dataset_fingerprint"),
                                    info.get("schedule_steps")))
    return runs


def find_same_training(cfg: TrainConfig, fingerprint: str | None,
                       runs: list[FinishedRun]) -> FinishedRun | None:
    """The first finished run trained exactly as `cfg` would be, on that dataset: the same
    training config, and its latest.pt at the end of the same schedule (a run resumed under a
    longer or shorter max_steps is not what a fresh run would give)."""
    for r in runs:
        if (fingerprint is not None and r.dataset_fingerprint == fingerprint
                and cfg.optim.max_steps is not None
                and r.config.optim.max_steps == cfg.optim.max_steps == r.schedule_steps
                and same_training(r.config, cfg)
                and int(ckpt.load(r.run_dir / ckpt.LATEST)["step"]) == r.schedule_steps):
            return r
    return None


def adopt_run(donor: FinishedRun, cfg: TrainConfig, run_dir: Path, data_root: Path) -> None:
    """Copy `donor`'s training into `run_dir` as if `cfg` had trained it there. latest.pt is
    written last, so an interrupted copy is simply redone (the run has no latest.pt yet)."""
    src, text = donor.run_dir, cfg.to_json()
    run_dir.mkdir(parents=True, exist_ok=True)
    if (src / ckpt.BEST).is_file():
        ckpt.save_with_config(src / ckpt.BEST, run_dir / ckpt.BEST, text)
    for log in LOGS:
        if (src / log).is_file():
            shutil.copy2(src / log, run_dir / log)
    if (src / "tb").is_dir():
        shutil.copytree(src / "tb", run_dir / "tb", dirs_exist_ok=True)
    if (src / "analysis").is_dir():   # reused by `analyze` only where its inputs still hold
        shutil.copytree(src / "analysis", run_dir / "analysis", dirs_exist_ok=True)
    (run_dir / "config.json").write_text(text)
    run = json.loads((src / "run.json").read_text())
    run.update(data=str(data_root.resolve()), reused_from=str(src.resolve()))
    (run_dir / "run.json").write_text(json.dumps(run, indent=2))
    ckpt.save_with_config(src / ckpt.LATEST, run_dir / ckpt.LATEST, text)


def adopt_evaluation(src: Path, run_dir: Path, spec: dict, fingerprint: str | None,
                     splits: list[str]) -> dict:
    """The donor's test metrics of the splits it evaluated exactly as this experiment would: the
    same evaluation record in its done.json (search, max samples, settings) on the same dataset.
    The run trains identically (`find_same_training`: the config, its eval.search, noise seed
    and batch size included) and evaluation is deterministic, so evaluating again would give
    these figures; its predictions and metrics files are copied. {split: metrics}."""
    done = Path(src) / "done.json"
    if not done.is_file():
        return {}
    state = json.loads(done.read_text())
    if state.get("eval") != spec:
        return {}
    out = {}
    for sp in splits:
        m = (state.get("metrics") or {}).get(sp)
        files = [Path(src) / f"predictions-{sp}.jsonl", Path(src) / f"metrics-{sp}.json"]
        if (m is None or fingerprint is None or m.get("dataset_fingerprint") != fingerprint
                or not all(f.is_file() for f in files)):
            continue
        for f in files:
            shutil.copy2(f, run_dir / f.name)
        out[sp] = m
    return out
