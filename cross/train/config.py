"""`TrainConfig`: the YAML schema of `cross train` (scenarios/train/*.yaml).

Sections (all `StrictModel`s: unknown keys, wrong types and bad choices are refused at load
with one sentence naming the file and the key):

- `model`  cross.config.ModelConfig (backbone, N = num_nodes, C, D, temperature, ...)
- `loss`   cross.config.LossConfig; `loss.supervision` is exactly `full`, `weak_2dof` or
           `weak_3dof`; `loss.hypotheses` is the training K (grid n_xy^2 n_yaw) and radii
- `data`   training resolution, split names, the initial-pose noise of the training labels
           (weak supervision centres its hypotheses on it), the simulated mono prior, the cache
- `optim`  AdamW + linear warm-up then cosine decay (the paper's recipe by default)
- `eval`   the evaluation settings (orientation / translation noise x exhaustive | c2f) and
           the validation that picks the best checkpoint (median localization error)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, model_validator

from simworld.config import ConfigError, StrictModel, load_config, validate
from simworld.dataset.derive import MonoPriorConfig

from ..config import LossConfig, ModelConfig, SearchConfig

MAX_STEPS = 100_000_000   # step counts beyond this are typos (bounds every step-valued count)

Supervision = Literal["full", "weak_2dof", "weak_3dof"]


class AugmentConfig(StrictModel):
    """Exact augmentations of training batches (cross/train/augment.py); off by default."""

    pano_roll: bool = False    # equirect: roll the panorama by a random whole column, yaw with it
    sat_rot90: bool = False    # rotate the tile by a random multiple of 90 deg, poses with it


class DataConfig(StrictModel):
    ground_size: tuple[int, int] = (256, 128)      # (W, H) of the ground tensor, multiples of 8
    sat_size: int = Field(128, ge=8, le=4096)               # S, multiple of 8
    train_split: str = "train"
    val_split: str = "val"
    # Noise of the initial pose given with every training sample (the weak labels).
    translation_noise_m: float = Field(20.0, ge=0)
    orientation_noise_deg: float = Field(180.0, ge=0, le=180)
    # weak_2dof only: Gaussian noise (sigma, degrees) on the yaw label, one fixed draw per
    # (seed, sample id) (cross/train/label_noise.py); 0: the true yaw.
    yaw_label_noise_deg: float = Field(0.0, ge=0)
    mono_prior: Optional[MonoPriorConfig] = MonoPriorConfig()   # null: no monocular guidance
    cache: bool = True                  # HDF5 cache of the resized splits
    cache_dir: Optional[str] = None     # default: the run folder
    num_workers: int = Field(0, ge=0, le=256)   # DataLoader workers
    augment: AugmentConfig = AugmentConfig()

    @model_validator(mode="after")
    def _sizes(self) -> "DataConfig":
        w, h = self.ground_size
        if w <= 0 or h <= 0 or w % 8 or h % 8:
            raise ValueError(f"data.ground_size {w}x{h} must be positive multiples of 8")
        if self.sat_size % 8:
            raise ValueError(f"data.sat_size {self.sat_size} must be a multiple of 8")
        return self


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


class EvalSetting(StrictModel):
    """One evaluation setting: initial-pose noise and the search (grid sizes derived if null)."""

    orientation_noise_deg: float = Field(180.0, ge=0, le=180)
    translation_noise_m: float = Field(20.0, ge=0)
    search: Literal["exhaustive", "c2f"] = "c2f"
    n_xy: Optional[int] = Field(None, ge=1)    # exhaustive grid; null: eval.search.n_xy
    n_yaw: Optional[int] = Field(None, ge=1)   # null: 1 (0 deg), 17 (<= 10 deg), scaled otherwise

    @property
    def name(self) -> str:
        return f"ori{self.orientation_noise_deg:g}_t{self.translation_noise_m:g}_{self.search}"

    def key(self) -> dict:
        return {"orientation_noise_deg": self.orientation_noise_deg,
                "translation_noise_m": self.translation_noise_m, "search": self.search}


def _odd(n: float, lo: int) -> int:
    n = max(lo, int(round(n)))
    return n if n % 2 else n + 1


def search_config(base: SearchConfig, s: EvalSetting) -> SearchConfig:
    """The SearchConfig of a setting: radii from its noise, yaw steps scaled to its range."""
    o = s.orientation_noise_deg
    if o == 0:
        n_yaw, c_yaw, f_yaw = 1, 1, 1
    elif o >= 180:
        n_yaw, c_yaw, f_yaw = base.n_yaw, base.c2f_coarse_yaw, base.c2f_fine_yaw
    elif o <= 10:
        n_yaw, c_yaw, f_yaw = 17, 5, base.c2f_fine_yaw
    else:
        n_yaw = _odd(base.n_yaw * o / 180, 17)
        c_yaw = _odd(base.c2f_coarse_yaw * o / 180, 5)
        f_yaw = base.c2f_fine_yaw
    return base.model_copy(update=dict(
        search=s.search, max_xy_m=s.translation_noise_m, max_yaw_deg=o,
        n_xy=s.n_xy or base.n_xy, n_yaw=s.n_yaw or n_yaw,
        c2f_coarse_yaw=c_yaw, c2f_fine_yaw=f_yaw))


class EvalConfig(StrictModel):
    # The first setting is the run's default one (metrics-SPLIT.json's top level).
    settings: list[EvalSetting] = Field(
        default_factory=lambda: [EvalSetting(orientation_noise_deg=180, search="c2f")],
        min_length=1)
    search: SearchConfig = SearchConfig()     # grid sizes / c2f shape shared by all settings
    noise_seed: int = Field(0, ge=0)          # experiment seed of the evaluation initial poses
    batch_size: int = Field(4, ge=1, le=65536)
    # Validation (best checkpoint on its median localization error).
    val_every: int = Field(0, ge=0, le=MAX_STEPS)           # steps; 0: only at the end
    val_setting: Optional[EvalSetting] = None  # null: the first setting, searched c2f
    val_max_samples: Optional[int] = Field(64, ge=1)

    def validation_setting(self) -> EvalSetting:
        if self.val_setting is not None:
            return self.val_setting
        return self.settings[0].model_copy(update={"search": "c2f"})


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
        if self.model.regression and self.loss.supervision != "full":
            raise ValueError("model.regression (pose regression) needs loss.supervision "
                             f"'full', got {self.loss.supervision!r}")
        return self

    @model_validator(mode="after")
    def _local_needs_full(self) -> "TrainConfig":
        if self.loss.hypotheses.n_local and self.loss.supervision != "full":
            raise ValueError("loss.hypotheses.n_local (negatives near the true pose) needs "
                             f"loss.supervision 'full', got '{self.loss.supervision}'")
        return self

    @model_validator(mode="after")
    def _label_noise(self) -> "TrainConfig":
        if self.data.yaw_label_noise_deg > 0 and self.loss.supervision != "weak_2dof":
            raise ValueError(f"data.yaw_label_noise_deg perturbs the yaw label of "
                             f"loss.supervision 'weak_2dof' only, got supervision "
                             f"'{self.loss.supervision}'")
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
