"""The evaluation settings (TrainConfig's `eval`): initial-pose noise x search, validation.

`search_config` turns one setting into the SearchConfig the model's search runs with.
"""

from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field

from simworld.config import StrictModel

from cross.config import SearchConfig

MAX_STEPS = 100_000_000   # step counts beyond this are typos (bounds every step-valued count)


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
    # Which samples a max-samples cut keeps (validation's val_max_samples, `cross eval
    # --max-samples`, an experiment's max_eval_samples): 'first' the split's first N; 'spread'
    # N evenly spaced over the split (sample floor(i * n / N)). Trajectory datasets list a
    # split drive by drive, so the first 48 kitti-like validation samples are one 48 m stretch
    # of one drive and the first 150 test samples two or three drives; spread covers every
    # drive at the same cost (docs/recipe.md).
    subset: Literal["first", "spread"] = "first"

    def validation_setting(self) -> EvalSetting:
        if self.val_setting is not None:
            return self.val_setting
        return self.settings[0].model_copy(update={"search": "c2f"})
