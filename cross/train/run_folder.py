"""`cross eval RUN --data DATASET --split SPLIT`: every configured setting of a run.

Writes RUN/predictions-SPLIT.jsonl (one record per sample and setting, `predict`) and
RUN/metrics-SPLIT.json (`metrics.metrics_file`: the first setting's SPEC keys at the top
level, `by_setting` with one object per setting), both atomically. An interrupted evaluation
resumes from its last finished batch (cross/evaluation/resume.py).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from simworld.config import ConfigError, check_out_dir
from simworld.dataset.errors import DatasetError
from simworld.dataset.io import atomic_write_text
from simworld.dataset.layout import DATASET_JSON
from simworld.dataset.manifest import WRITING_MARKER
from simworld.dataset.reader import read_dataset_json, split_ids

from cross.evaluation.config import EvalSetting
from cross.evaluation.metrics import metrics_file
from cross.evaluation.predict import eval_dataset, predict
from cross.evaluation.resume import PartialPredictions, file_sha256
from cross.models.cross_model import CrossModel
from cross.models.inference import SEARCH_VERSION
from cross.train import checkpoint as ckpt
from cross.train.config import TrainConfig, config_from_json
from cross.train.distributed import DistInfo

# The files of a run folder besides the checkpoints (cross/train/checkpoint.py).
LOG, VAL_LOG, RUN_JSON, CONFIG_JSON = "train_log.jsonl", "val_log.jsonl", "run.json", "config.json"


def select_device(pref: str, info: DistInfo) -> torch.device:
    if pref == "cpu" or (pref == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ConfigError("device is 'cuda' but no CUDA device is available.")
    return torch.device("cuda", info.local_rank % torch.cuda.device_count())


def trainable_state(model: torch.nn.Module) -> dict:
    """State dict without frozen parameters (the DINOv2 weights come from their own file)."""
    frozen = {n for n, p in model.named_parameters() if not p.requires_grad}
    return {k: v for k, v in model.state_dict().items() if k not in frozen}


def load_trainable_state(model: torch.nn.Module, state: dict) -> None:
    frozen = {n for n, p in model.named_parameters() if not p.requires_grad}
    missing, unexpected = model.load_state_dict(state, strict=False)
    bad = [k for k in missing if k not in frozen] + list(unexpected)
    if bad:
        raise ConfigError(f"checkpoint does not match the model (e.g. key '{bad[0]}').")


def build_model(cfg: TrainConfig, device: torch.device) -> CrossModel:
    torch.manual_seed(cfg.seed)
    return CrossModel(cfg.model).to(device)


def check_run_dir(run_dir: Path, resume: bool) -> None:
    """Refuse a run folder that would damage something: inside a dataset (or a dataset
    itself), or an existing run's folder without `resume` (its logs would be overwritten)."""
    check_out_dir(run_dir)
    run = run_dir.resolve()
    for d in (run, *run.parents):   # the training dataset among them, if --out is in it
        if (d / DATASET_JSON).is_file() or (d / WRITING_MARKER).is_file():
            raise ConfigError(f"--out {run_dir}: lies inside the dataset {d}; a run folder "
                              f"must be outside every dataset (nothing is written into one).")
    held = [n for n in (ckpt.LATEST, ckpt.BEST, LOG, VAL_LOG, CONFIG_JSON, RUN_JSON)
            if (run_dir / n).exists()]
    if held and not resume:
        raise ConfigError(f"--out {run_dir}: already holds a run ({held[0]}); pass --resume to "
                          f"continue it or choose another --out.")


def truncate_log(path: Path, step: int) -> None:
    """Keep the log lines with step <= `step` (resume: no duplicate steps)."""
    if not path.is_file():
        return
    keep = []
    lines = path.read_text().splitlines()
    for line in lines:
        if line.strip():
            try:
                if json.loads(line)["step"] <= step:
                    keep.append(line)
            except (json.JSONDecodeError, KeyError, TypeError):
                break  # a torn last line from a crash
    if len(keep) == len(lines):
        return
    atomic_write_text(path, "".join(l + "\n" for l in keep))


def tensorboard_writer(run_dir: Path, enabled: bool):
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # tensorboard not installed: skip silently
        return None
    return SummaryWriter(str(run_dir / "tb"))


def read_checkpoint(run_dir: Path, which: str = "best") -> tuple[Path, dict, TrainConfig]:
    """(file, checkpoint dict, config) of a run folder's best.pt (or latest.pt) when `which`
    is 'best', else latest.pt; no model is built."""
    run_dir = Path(run_dir)
    path = run_dir / (ckpt.BEST if which == "best" else ckpt.LATEST)
    if not path.is_file():
        path = run_dir / ckpt.LATEST
    if not path.is_file():
        raise ConfigError(f"{run_dir}: no checkpoint (best.pt / latest.pt); train it first.")
    state = ckpt.load(path, check_finite=True)
    return path, state, config_from_json(state["config"], str(path))


def model_of(cfg: TrainConfig, state: dict, device: str | None = None):
    """(model in eval mode, device) with a checkpoint's weights."""
    dev = select_device(device or cfg.device, DistInfo())
    model = build_model(cfg, dev)
    load_trainable_state(model, state["model"])
    model.eval()
    return model, dev


def load_run(run_dir: Path, which: str = "best", device: str | None = None):
    """(config, model in eval mode, checkpoint dict) of a run folder."""
    _, state, cfg = read_checkpoint(run_dir, which)
    model, dev = model_of(cfg, state, device)
    return cfg, model, state, dev


def run_data(run_dir: Path) -> str | None:
    p = Path(run_dir) / RUN_JSON
    return json.loads(p.read_text())["data"] if p.is_file() else None


def evaluate_run(run_dir: str | Path, data: str | Path | None, split: str, *,
                 settings: list[EvalSetting] | None = None, max_samples: int | None = None,
                 checkpoint: str = "best", progress: bool = True,
                 search: str | None = None, reuse: bool = False) -> dict:
    """Evaluate every setting on `split`; returns the metrics document (also written).
    `reuse`: return the split's metrics file as it is when its predictions were made from the
    same checkpoint, dataset and settings (predictions-SPLIT.key.json), without predicting."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir}: no such run folder.")
    data = data or run_data(run_dir)
    if data is None:
        raise ConfigError(f"{run_dir}: no --data given and run.json names no dataset.")
    data_root = Path(data)
    try:
        doc = read_dataset_json(data_root)
        if not split_ids(doc, split, data_root):
            raise ConfigError(f"{data_root}: split '{split}' has no samples.")
    except DatasetError as e:
        raise ConfigError(str(e)) from None
    ckpt_path, state, cfg = read_checkpoint(run_dir, checkpoint)
    settings = settings or cfg.eval.settings
    if search is not None:
        settings = [s for s in settings if s.search == search]
        if not settings:
            raise ConfigError(f"{run_dir}: the config lists no '{search}' evaluation setting.")
    partial = PartialPredictions(run_dir / f"predictions-{split}.partial.jsonl", {
        "split": split, "checkpoint_sha256": file_sha256(ckpt_path),
        "dataset_fingerprint": doc.get("fingerprint"), "max_samples": max_samples,
        "eval": cfg.eval.model_dump(mode="json", exclude={"settings"}),
        "settings": [s.model_dump(mode="json") for s in settings],
        "search_version": SEARCH_VERSION})
    metrics_path = run_dir / f"metrics-{split}.json"
    if reuse and partial.finished_matches() and metrics_path.is_file():
        return json.loads(metrics_path.read_text())
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    model, device = model_of(cfg, state)
    records, finished = [], False
    if partial.kept:
        print(f"{run_dir}: resuming the {split} evaluation ({len(partial.kept)} predictions "
              f"kept from {partial.path.name})", file=sys.stderr)
    partial.key_path.unlink(missing_ok=True)   # the files below are about to change
    partial.open()
    try:
        for s in settings:
            try:
                ds = eval_dataset(cfg.data, cfg.eval, data_root, split, s,
                                  run_dir if cfg.data.cache else None)
            except DatasetError as e:
                raise ConfigError(str(e)) from None
            kept = [r for r in partial.kept if r["setting"] == s.name]   # whole batches
            records += kept + predict(model, ds, cfg.eval, s, split, device, max_samples,
                                      progress, cfg.data.num_workers, start=len(kept),
                                      on_batch=partial.append)
        atomic_write_text(run_dir / f"predictions-{split}.jsonl",
                          "".join(json.dumps(r) + "\n" for r in records))
        out = metrics_file(records, split, extra={
            "checkpoint_step": int(state["step"]), "dataset_fingerprint": doc.get("fingerprint"),
            "supervision": cfg.loss.supervision, "device": str(device)})
        atomic_write_text(metrics_path, json.dumps(out, indent=2))
        finished = True   # the key is written last: it vouches for both files
    finally:
        partial.close(finished)
    return out
