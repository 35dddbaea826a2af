"""`DataConfig`: what the training and evaluation datasets are made of (TrainConfig's `data`).

Training resolution, split names, the initial-pose noise of the training labels, the simulated
monocular prior, the HDF5 cache and the exact augmentations (cross/train/augment.py).
"""

from __future__ import annotations

from typing import Optional

from pydantic import Field, model_validator

from simworld.config import StrictModel

from cross.data.derive import MonoPriorConfig


class AugmentConfig(StrictModel):
    """Augmentations of training batches (cross/train/augment.py); off by default. The
    geometric ones are exact (images and poses change together); `color` changes only the
    colours, so every label stays exact too."""

    pano_roll: bool = False    # equirect: roll the panorama by a random whole column, yaw with it
    sat_rot90: bool = False    # rotate the tile by a random multiple of 90 deg, poses with it
    mirror: bool = False       # half the samples: the world mirrored east-west about the tile
                               # centre (ground image and tile flipped, poses mirrored)
    # photometric jitter of strength c: each ground image and each tile on its own gets
    # brightness, contrast and saturation factors uniform in [1 - c, 1 + c] (torchvision's
    # ColorJitter order and clamping); towns of another style look different. 0: off.
    color: float = Field(0.0, ge=0, le=1)

    @property
    def enabled(self) -> bool:
        """Whether any augmentation is on (each field's off value is its default)."""
        return any(getattr(self, k) != f.default for k, f in type(self).model_fields.items())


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
    # Every training batch from one town (cross/train/data.py): the other samples of a batch
    # are the misaligned pairs of 3-DoF weak supervision, and a town of another style is told
    # apart without any geometry. False: batches drawn over the whole split.
    town_batches: bool = False

    @model_validator(mode="after")
    def _sizes(self) -> "DataConfig":
        w, h = self.ground_size
        if w <= 0 or h <= 0 or w % 8 or h % 8:
            raise ValueError(f"data.ground_size {w}x{h} must be positive multiples of 8")
        if self.sat_size % 8:
            raise ValueError(f"data.sat_size {self.sat_size} must be a multiple of 8")
        return self
