"""`cross train`: the training loop (single process or torchrun DDP).

Files in the run folder RUN:
- `config.json`     the resolved TrainConfig;  `run.json`: dataset path + fingerprint, device
- `train_log.jsonl` one object per logged step: {"step", "loss", "rank", "mono", "logit_scale",
                    "lr", "grad_norm", "epoch", "samples_per_s", "time_s", "depth_corr",
                    "depth_ratio", "node_sky"} (step = optimizer steps done, 1-based; loss
                    averaged over DDP processes; the last three: `health`, this process's batch)
- `val_log.jsonl`   {"step", "val_loc_median_m", "val_ori_median_deg", "n"} per validation
- `latest.pt`, `best.pt` (best validation median localization error), see `checkpoint`;
  with `optim.ema_decay` their 'model' is the weights' moving average (what validation
  scored) and 'train_model' the trained weights that `--resume` continues (`ema`)

Determinism: the model is initialised after `torch.manual_seed(seed)`; the batch order is a
function of (seed, step) (`data.StepBatchSampler`); the hypothesis generator of step s is
`Generator().manual_seed(seed * 1000003 + s)`, drawn over the global batch with each process
keeping its rows (`distributed.step_generator`), so DDP draws what one process draws.
So `--resume` needs no RNG state: it reloads weights + optimizer at the checkpoint step, truncates the logs to that step and continues
the same schedule and batch order. `--max-steps N` stops at step N; the schedule length is
the config's (optim.max_steps, else epochs x steps per epoch). `data.yaw_label_noise_deg`
(weak_2dof) offsets each sample's yaw label by a fixed draw of (seed, sample id) before the
loss (`label_noise.noisy_yaw_labels`), so it too survives `--resume` unchanged.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from simworld.config import ConfigError
from simworld.dataset.errors import DatasetError
from simworld.dataset.io import atomic_write_text

from cross.evaluation.predict import eval_dataset, predict
from cross.train import checkpoint as ckpt
from cross.train.augment import augment_batch, augment_generator
from cross.train.config import TrainConfig, config_from_json, same_training
from cross.train.data import check_dataset, train_dataset, train_loader
from cross.train.distributed import (
    average_gradients, init_from_env, reduce_scalar, step_generator, step_loss,
)
from cross.train.ema import WeightAverage
from cross.train.health import depth_health, nonfinite_message
from cross.train.label_noise import noisy_yaw_labels
from cross.train.run_folder import (
    CONFIG_JSON, LOG, RUN_JSON, VAL_LOG, build_model, check_run_dir, load_trainable_state,
    select_device, tensorboard_writer, trainable_state, truncate_log,
)


class TrainingError(RuntimeError):
    """Training stopped (e.g. a non-finite loss); the message is one sentence."""


@dataclass
class TrainResult:
    run_dir: Path
    step: int
    best_val: float | None
    stopped: str            # 'done' | 'max_steps'


def build_optimizer(cfg: TrainConfig, model: torch.nn.Module) -> torch.optim.Optimizer:
    o = cfg.optim
    params = [p for p in model.parameters() if p.requires_grad]
    return torch.optim.AdamW(params, lr=o.lr, weight_decay=o.weight_decay, betas=o.betas)


def schedule_steps(cfg: TrainConfig, n_train: int) -> int:
    if cfg.optim.max_steps is not None:
        return cfg.optim.max_steps
    return cfg.optim.epochs * max(1, n_train // cfg.optim.batch_size)


def validate_model(model, cfg: TrainConfig, data_root: Path, run_dir: Path,
                   device: torch.device) -> dict:
    """Median localization error on the validation split (the best-checkpoint criterion)."""
    setting = cfg.eval.validation_setting()
    ds = eval_dataset(cfg.data, cfg.eval, data_root, cfg.data.val_split, setting, run_dir)
    recs = predict(model, ds, cfg.eval, setting, cfg.data.val_split, device,
                   cfg.eval.val_max_samples, num_workers=cfg.data.num_workers)
    return {"val_loc_median_m": float(np.median([r["loc_err_m"] for r in recs])),
            "val_ori_median_deg": float(np.median([r["ori_err_deg"] for r in recs])),
            "n": len(recs), "setting": setting.name}


def train(cfg: TrainConfig, data: str | Path, out: str | Path, *, resume: bool = False,
          max_steps: int | None = None, progress: bool = True, loss_fn=step_loss) -> TrainResult:
    """Train `cfg` on dataset `data` into run folder `out` (see the module docstring)."""
    data_root, run_dir = Path(data), Path(out)
    if max_steps is not None and max_steps < 1:
        raise ConfigError(f"--max-steps must be at least 1, got {max_steps}.")
    doc = check_dataset(cfg, data_root)
    check_run_dir(run_dir, resume)
    latest = run_dir / ckpt.LATEST
    info = init_from_env("cuda" if cfg.device != "cpu" and torch.cuda.is_available() else "cpu")
    device = select_device(cfg.device, info)
    if cfg.optim.batch_size % info.world:
        raise ConfigError(f"optim.batch_size {cfg.optim.batch_size} must be divisible by the "
                          f"{info.world} processes.")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    state = None
    if resume and latest.is_file():
        ckpt.clean_stale_tmp(run_dir)
        state = ckpt.load(latest)
        if not same_training(config_from_json(state["config"], str(latest)), cfg):
            raise ConfigError(f"{run_dir}: the config differs from the one this run was "
                              f"trained with; resume it with the same config.")
        if state["dataset_fingerprint"] != doc.get("fingerprint"):
            raise ConfigError(f"{data_root}: not the dataset this run was trained on "
                              f"(fingerprint differs).")
    run_dir.mkdir(parents=True, exist_ok=True)
    if state is not None and info.main and state["config"] != cfg.to_json():
        # the same training under another cache folder or test settings: the checkpoints
        # carry the config they are now used with (evaluation and analyses read it)
        for name in (ckpt.BEST, ckpt.LATEST):
            if (run_dir / name).is_file():
                ckpt.save_with_config(run_dir / name, run_dir / name, cfg.to_json())
    try:  # the first process builds the cache, the others then read it
        if info.main:
            ds = train_dataset(cfg, data_root, run_dir)
        if info.enabled:
            torch.distributed.barrier()
        if not info.main:
            ds = train_dataset(cfg, data_root, run_dir)
    except DatasetError as e:
        raise ConfigError(str(e)) from None
    if cfg.optim.batch_size > len(ds):
        raise ConfigError(f"optim.batch_size {cfg.optim.batch_size} exceeds the {len(ds)} "
                          f"samples of split '{cfg.data.train_split}'.")
    if cfg.data.augment.mirror and not ds[0]["ground_camera"].mirrors_exactly():
        raise ConfigError(f"data.augment.mirror: the {ds[0]['ground_camera'].model} camera of "
                          f"{data_root} is not mirror-symmetric (principal point off u = W / 2 "
                          "or skew), so a flipped image is not an exact pair; switch it off.")
    total = schedule_steps(cfg, len(ds))
    stop = total if max_steps is None else min(total, max_steps)

    model = build_model(cfg, device)
    opt = build_optimizer(cfg, model)
    start, best_val, best_step = 0, None, None
    if state is not None:
        if info.main:
            state = ckpt.reconcile_best(run_dir, state)
        load_trainable_state(model, state[ckpt.TRAIN_MODEL if cfg.optim.ema_decay else "model"])
        opt.load_state_dict(state["optim"])
        start, best_val, best_step = int(state["step"]), state["best_val"], state["best_step"]
    ema = WeightAverage(model, cfg.optim.ema_decay) if cfg.optim.ema_decay else None
    if ema is not None and state is not None:
        load_trainable_state(ema.average, state["model"])
    scored = ema.average if ema is not None else model   # what validation and 'model' hold
    if info.main:
        if state is None:
            for name in (LOG, VAL_LOG):
                (run_dir / name).unlink(missing_ok=True)
        else:
            truncate_log(run_dir / LOG, start)
            truncate_log(run_dir / VAL_LOG, start)
        (run_dir / CONFIG_JSON).write_text(cfg.to_json())
        atomic_write_text(run_dir / RUN_JSON, json.dumps({
            "data": str(data_root.resolve()), "dataset_fingerprint": doc.get("fingerprint"),
            "device": str(device), "world_size": info.world, "schedule_steps": total}, indent=2))

    def save(step: int, best: bool) -> None:
        if not info.main:
            return
        obj = {"step": step, "model": trainable_state(scored), "optim": opt.state_dict(),
               "best_val": best_val, "best_step": best_step, "config": cfg.to_json(),
               "dataset_fingerprint": doc.get("fingerprint"), "world_size": info.world}
        if ema is not None:
            obj[ckpt.TRAIN_MODEL] = trainable_state(model)
        if best:   # best first: a kill between the writes leaves best.pt ahead, never stale
            ckpt.save_atomic(obj, run_dir / ckpt.BEST)
        ckpt.save_atomic(obj, run_dir / ckpt.LATEST)

    def validate(step: int) -> None:
        nonlocal best_val, best_step
        improved = False
        if info.main:
            v = validate_model(scored, cfg, data_root, run_dir, device)
            with open(run_dir / VAL_LOG, "a") as f:
                f.write(json.dumps({"step": step, **v}) + "\n")
            if best_val is None or v["val_loc_median_m"] < best_val:
                best_val, best_step, improved = v["val_loc_median_m"], step, True
        save(step, improved)
        if info.enabled:
            torch.distributed.barrier()

    if start >= stop:
        if not (run_dir / ckpt.BEST).is_file():
            validate(start)
        return TrainResult(run_dir, start, best_val, "done" if start >= total else "max_steps")

    loader = train_loader(ds, cfg, start, stop, info.rank, info.world)
    params = [p for p in model.parameters() if p.requires_grad]
    red = "sum" if cfg.loss.reduction == "sum" else "mean"
    tb = tensorboard_writer(run_dir, cfg.tensorboard and info.main)
    bar = None
    if progress and info.main:
        bar = tqdm(total=stop, initial=start, desc="train", unit="step", dynamic_ncols=True)
    log = open(run_dir / LOG, "a") if info.main else None
    t_start = time.perf_counter()
    model.train()
    step = start
    try:
        for batch in loader:
            t0 = time.perf_counter()
            lr = ckpt.lr_at(step, cfg.optim.lr, cfg.optim.warmup_steps, total,
                            cfg.optim.min_lr_ratio)
            for g in opt.param_groups:
                g["lr"] = lr
            batch = batch.to(device)
            aug = cfg.data.augment
            if aug.enabled:
                batch = augment_batch(batch, aug, augment_generator(
                    cfg.seed, step, info.rank, batch.ground.shape[0], info.world))
            if cfg.data.yaw_label_noise_deg > 0:   # weak_2dof only (TrainConfig checks)
                batch = noisy_yaw_labels(batch, cfg.seed, cfg.data.yaw_label_noise_deg)
            gen = step_generator(cfg.seed, step, info, batch.ground.shape[0])
            out = loss_fn(model, batch, cfg.loss.at_step(step), gen, info)
            loss_val = float(reduce_scalar(out["loss"].detach(), info.world, red))
            if not math.isfinite(loss_val):
                raise TrainingError(nonfinite_message(step + 1, loss_val, "loss", run_dir, latest))
            opt.zero_grad(set_to_none=True)
            out["loss"].backward()
            average_gradients(params, info.world, red)
            if cfg.optim.grad_clip is not None:
                gn = float(torch.nn.utils.clip_grad_norm_(params, cfg.optim.grad_clip))
            else:
                gn = float(torch.linalg.vector_norm(torch.stack(
                    [p.grad.norm() for p in params if p.grad is not None])))
            if not math.isfinite(gn):
                raise TrainingError(nonfinite_message(step + 1, gn, "gradient norm", run_dir, latest))
            opt.step()
            if ema is not None:
                ema.update(model, step)
            bad = [n for n, p in model.named_parameters()
                   if p.requires_grad and not torch.isfinite(p).all()]
            if bad:   # e.g. an overflowing update: never go on (or save) with such weights
                raise TrainingError(nonfinite_message(step + 1, float("nan"), f"weights ({bad[0]})",
                                               run_dir, latest))
            step += 1
            dt = time.perf_counter() - t0
            rank_val = float(reduce_scalar(out["rank"], info.world, red))   # every process
            mono_val = float(reduce_scalar(out["mono"], info.world, red))
            if info.main and (step % cfg.optim.log_every == 0 or step == stop):
                rec = {"step": step, "loss": loss_val, "rank": rank_val, "mono": mono_val,
                       "logit_scale": float(out["logit_scale"]), "lr": lr, "grad_norm": gn,
                       "epoch": step / max(1, len(ds) // cfg.optim.batch_size),
                       "samples_per_s": cfg.optim.batch_size / dt,
                       "time_s": time.perf_counter() - t_start,
                       **depth_health(out["nodes"], batch.ground_depth)}
                log.write(json.dumps(rec) + "\n")
                log.flush()
                if tb is not None:
                    for k in ("loss", "rank", "mono", "logit_scale", "lr"):
                        tb.add_scalar(f"train/{k}", rec[k], step)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{loss_val:.3f}", lr=f"{lr:.1e}")
            ve, ce = cfg.eval.val_every, cfg.checkpoint_every
            if step < stop and ve and step % ve == 0:
                validate(step)
            elif step < stop and ce and step % ce == 0:
                save(step, False)
        validate(step)
        if tb is not None and best_val is not None:
            tb.add_scalar("val/loc_median_m", best_val, step)
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.close()
        if tb is not None:
            tb.close()
    return TrainResult(run_dir, step, best_val, "done" if step >= total else "max_steps")
