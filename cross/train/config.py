"""`TrainConfig`: the YAML schema of `cross train` (scenarios/train/*.yaml).

Sections (all `StrictModel`s: unknown keys, wrong types and bad choices are refused at load
with one sentence naming the file and the key):

- `model`  cross.config.ModelConfig (backbone, N = num_nodes, C, D, temperature, ...)
- `loss`   cross.config.LossConfig; `loss.supervision` is exactly `full`, `weak_2dof` or
           `weak_3dof`; `loss.hypotheses` is the training K (grid n_xy^2 n_yaw) and radii
- `data`   training resolution, split names, the initial-pose noise of the training labels
           (weak supervision centres its hypotheses on it), the simulated mono prior, the cache
- `optim`  AdamW + linear warm-up then cosine decay (the paper's recipe by default); an
           optional moving average of the weights (`ema_decay`, cross/train/ema.py)
- `eval`   the evaluation settings (orientation / translation noise x exhaustive | c2f) and
           the validation that picks the best checkpoint (median localization error)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, model_validator

from simworld.config import ConfigError, StrictModel, load_config, validate

from cross.config import LossConfig, ModelConfig, migrate_model_keys
from cross.data.config import DataConfig
from cross.evaluation.config import MAX_STEPS, EvalConfig

Supervision = Literal["full", "weak_2dof", "weak_3dof"]


class OptimConfig(StrictModel):
    lr: float = Field(1e-4, gt=0)
    weight_decay: float = Field(0.01, ge=0)
    betas: tuple[float, float] = (0.9, 0.999)
    warmup_steps: int = Field(500, ge=0, le=MAX_STEPS)       # linear warm-up from 0, then cosine to min_lr
    min_lr_ratio: float = Field(0.0, ge=0, le=1)
    grad_clip: Optional[float] = Field(1.0, gt=0)
    batch_size: int = Field(8, ge=1, le=65536)   # global batch (split over DDP processes)
    # Length of the schedule: max_steps if given, else epochs x (train samples // batch).
    # `--max-steps N` stops at step N without changing the schedule (so --resume continues it).
    max_steps: Optional[int] = Field(None, ge=1, le=MAX_STEPS)
    epochs: int = Field(20, ge=1, le=1_000_000)
    log_every: int = Field(1, ge=1, le=MAX_STEPS)
    # Validation, best.pt and latest.pt's 'model' hold an exponential moving average of the
    # trained weights with this decay (cross/train/ema.py); null: the trained weights themselves.
    ema_decay: Optional[float] = Field(None, gt=0, lt=1)


class TrainConfig(StrictModel):
    name: str = "cross"
    model: ModelConfig = ModelConfig()
    loss: LossConfig = LossConfig()
    data: DataConfig = DataConfig()
    optim: OptimConfig = OptimConfig()
    eval: EvalConfig = EvalConfig()
    seed: int = Field(0, ge=0)
    device: Literal["auto", "cpu", "cuda"] = "auto"
    threads: Optional[int] = Field(None, ge=1)   # torch intra-op threads; null: torch default
    checkpoint_every: int = Field(0, ge=0, le=MAX_STEPS)       # steps; 0: at every validation and the end
    tensorboard: bool = True                     # only if tensorboard is installed

    @model_validator(mode="after")
    def _regression_needs_full(self) -> "TrainConfig":
        if self.model.objective.kind == "regression" and self.loss.supervision != "full":
            raise ValueError("model.objective kind 'regression' (pose regression) needs loss.supervision "
                             f"'full', got {self.loss.supervision!r}")
        return self

    @model_validator(mode="after")
    def _label_noise(self) -> "TrainConfig":
        if self.data.yaw_label_noise_deg > 0 and self.loss.supervision != "weak_2dof":
            raise ValueError(f"data.yaw_label_noise_deg perturbs the yaw label of "
                             f"loss.supervision 'weak_2dof' only, got supervision "
                             f"'{self.loss.supervision}'")
        return self

    @model_validator(mode="after")
    def _sure_negatives_are_sure(self) -> "TrainConfig":
        # the weak sure negatives lie outside the hypotheses' box, which must hold the truth
        l, h, d = self.loss, self.loss.hypotheses, self.data
        if l.weak_outside_negatives and d.translation_noise_m > h.max_xy_m:
            raise ValueError(f"loss.weak_outside_negatives are drawn outside the "
                             f"+-loss.hypotheses.max_xy_m = {h.max_xy_m} m square, but "
                             f"data.translation_noise_m = {d.translation_noise_m} m puts the "
                             f"truth outside it; expected max_xy_m >= translation_noise_m")
        if l.weak_yaw_negatives and d.orientation_noise_deg > h.max_yaw_deg:
            raise ValueError(f"loss.weak_yaw_negatives are drawn outside the "
                             f"+-loss.hypotheses.max_yaw_deg = {h.max_yaw_deg} deg band, but "
                             f"data.orientation_noise_deg = {d.orientation_noise_deg} puts the "
                             f"truth's yaw outside it; expected max_yaw_deg >= "
                             f"orientation_noise_deg")
        return self

    @property
    def supervision(self) -> str:
        return self.loss.supervision

    def to_json(self) -> str:
        return json.dumps(self.model_dump(mode="json"), indent=2, sort_keys=True)


def load_train_config(path: str | Path, overrides: dict | None = None) -> TrainConfig:
    """Read and validate a training YAML (ConfigError: one sentence naming file and key)."""
    return load_config(TrainConfig, path, overrides)


def config_from_json(text: str, source: str) -> TrainConfig:
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        raise ConfigError(f"{source}: not valid JSON.") from None
    if isinstance(data, dict) and isinstance(data.get("model"), dict):   # runs stored earlier
        data = dict(data, model=migrate_model_keys(data["model"]))
    return validate(TrainConfig, data, source)


def training_identity(cfg: "TrainConfig") -> dict:
    """What a run's weights depend on: the config without its name, optim.max_steps
    (`--max-steps` and longer schedules extend a run), what is written where (data.cache_dir,
    checkpoint_every, tensorboard) and the test evaluation settings; the validation setting
    stays, since it picks best.pt."""
    d = cfg.model_dump(mode="json")
    for k in ("name", "checkpoint_every", "tensorboard"):
        d.pop(k)
    d["optim"].pop("max_steps")
    d["data"].pop("cache_dir")
    d["eval"]["settings"] = None
    d["eval"]["val_setting"] = cfg.eval.validation_setting().model_dump(mode="json")
    return d


def same_training(a: "TrainConfig", b: "TrainConfig") -> bool:
    """Whether a run trained with `a` may continue (or be reused) under `b`."""
    return training_identity(a) == training_identity(b)
