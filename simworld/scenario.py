"""Scenario files (scenarios/*.yaml): what a dataset is made of, validated strictly at load.

A scenario names the towns (same-area towns shared by train/val/test_same, cross-area towns
for test_cross), the ground and satellite cameras, the appearance gap between the views, the
transient vehicles, the render backend and how many samples each split gets. Everything else
(every random draw) follows from (scenario, seed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_serializer, model_validator

from simworld.config import ConfigError, StrictModel, apply_overrides, load_yaml, validate
from simworld.geometry import ground_camera_class, ground_camera_from_fov
from simworld.render.appearance import AppearanceConfig
from simworld.town.config import TownConfig

SPLITS = ("train", "val", "test_same", "test_cross")
# VIGOR's cities and the metres per pixel its loaders hard-code at 640 px: same-area towns map
# to NewYork / Seattle, cross-area towns to SanFrancisco / Chicago (the VIGOR export's cities).
CITIES = ("NewYork", "Seattle", "SanFrancisco", "Chicago")
SAME_AREA_CITIES = ("NewYork", "Seattle")
CROSS_AREA_CITIES = ("SanFrancisco", "Chicago")
CITY_MPP = {"NewYork": 0.113248, "Seattle": 0.100817, "SanFrancisco": 0.118141, "Chicago": 0.111262}


class TownEntry(TownConfig):
    """A town of the scenario: TownConfig plus an optional fixed seed (default: derived from
    the scenario seed and the town's position in the list, so `--seed` changes every town)."""
    seed: int | None = Field(None, ge=0)


class GroundCameraConfig(StrictModel):
    model: str = "equirect"    # a name of simworld.geometry.GROUND_CAMERAS
    width: int = Field(512, ge=16, le=8192)
    height: int = Field(256, ge=8, le=4096)
    # field of view across the width: pinhole (< 170) and fisheye (its image circle); the
    # equirect panorama always sees 360 x 180 degrees
    hfov_deg: float = Field(81.0, gt=10.0, le=360.0)   # each camera checks its own range
    height_m: float = Field(2.5, gt=0.3, le=20.0)      # camera centre above the ground surface
    height_jitter_m: float = Field(0.0, ge=0.0, le=1.0)
    # where ground poses are drawn: on sidewalks, on carriageways, or both
    placement: Literal["sidewalk", "road", "both"] = "both"
    # 'random': independent poses; 'trajectory': frames along driving trajectories (kitti-like)
    sampling: Literal["random", "trajectory"] = "random"
    frame_spacing_m: float = Field(1.0, gt=0.1, le=20.0)   # trajectory sampling only
    frames_per_sequence: int = Field(50, ge=2, le=100000)  # trajectory sampling only
    clearance_m: float = Field(0.6, ge=0.0, le=5.0)  # min distance to buildings, trees, vehicles

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        ground_camera_class(v)   # ValueError naming the registered models
        return v

    @model_validator(mode="after")
    def _shape(self):
        if self.width % 8 or self.height % 8:
            raise ValueError(f"ground image size {self.width}x{self.height} must be multiples of 8")
        ground_camera_from_fov(self.model, self.width, self.height, self.hfov_deg)  # or ValueError
        return self


class SatelliteConfig(StrictModel):
    size: int = Field(640, ge=16, le=8192)
    # metres per pixel: a number, or 'vigor' for the town's VIGOR city value (export-ready)
    mpp: float | Literal["vigor"] = "vigor"
    # 'central_quarter': true position uniform in the central quarter (VIGOR);
    # 'near_center': tile centred on the camera up to center_jitter_m away (KITTI)
    position: Literal["central_quarter", "near_center"] = "central_quarter"
    center_jitter_m: float = Field(0.0, ge=0.0, le=50.0)
    semi_positives: bool = True   # VIGOR's three semi-positive neighbour tiles (RGB)
    # keep every (positive) tile inside the town, so no tile shows the void beyond its edge
    inside_town: bool = True

    @model_validator(mode="after")
    def _shape(self):
        if self.size % 8:
            raise ValueError(f"satellite size {self.size} must be a multiple of 8")
        if isinstance(self.mpp, float) and not (0.01 <= self.mpp <= 5.0):
            raise ValueError(f"satellite mpp {self.mpp} must lie in [0.01, 5.0]")
        return self


class TransientConfig(StrictModel):
    probability: float = Field(0.5, ge=0.0, le=1.0)  # chance a vehicle differs in the ground capture


class RenderConfig(StrictModel):
    backend: Literal["mujoco", "pyrender"] = "mujoco"


MAX_SPLIT_SAMPLES = 1_000_000   # far beyond any dataset this testbed writes; bounds typos


class SplitSizes(StrictModel):
    train: int = Field(ge=0, le=MAX_SPLIT_SAMPLES)
    val: int = Field(ge=0, le=MAX_SPLIT_SAMPLES)
    test_same: int = Field(ge=0, le=MAX_SPLIT_SAMPLES)
    test_cross: int = Field(ge=0, le=MAX_SPLIT_SAMPLES)


class TownsConfig(StrictModel):
    same_area: list[TownEntry] = Field(min_length=1)
    cross_area: list[TownEntry] = Field(default_factory=list)
    # held-out validation towns: when given, the val split is drawn from these towns alone and
    # the same-area towns' val cells stay unused, so train and test_same keep the places they
    # have without them (simworld/sampling.py)
    val_area: list[TownEntry] = Field(default_factory=list)

    def entries(self) -> list[tuple[str, TownEntry]]:
        """(area, entry) in town-index order: same-area, then cross-area, then validation towns
        (appended last, so adding them keeps every other town's index and seed)."""
        return ([("same", t) for t in self.same_area] + [("cross", t) for t in self.cross_area]
                + [("val", t) for t in self.val_area])

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        data = handler(self)
        if not data.get("val_area"):   # scenarios without them keep their resolved form
            data.pop("val_area", None)
        return data


class SplitLayoutConfig(StrictModel):
    """How same-area towns are cut into disjoint places for train / val / test_same."""
    cell_m: float = Field(40.0, ge=5.0, le=1000.0)   # side of the square cells assigned to splits
    val_share: float = Field(0.15, ge=0.0, lt=1.0)
    test_share: float = Field(0.2, ge=0.0, lt=1.0)


class Scenario(StrictModel):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    seed: int = Field(0, ge=0)
    towns: TownsConfig
    splits: SplitSizes
    split_layout: SplitLayoutConfig = Field(default_factory=SplitLayoutConfig)
    ground: GroundCameraConfig = Field(default_factory=GroundCameraConfig)
    satellite: SatelliteConfig = Field(default_factory=SatelliteConfig)
    appearance: AppearanceConfig = Field(default_factory=AppearanceConfig)
    transients: TransientConfig = Field(default_factory=TransientConfig)
    render: RenderConfig = Field(default_factory=RenderConfig)

    @model_validator(mode="after")
    def _consistent(self):
        if self.splits.test_cross > 0 and not self.towns.cross_area:
            raise ValueError("splits.test_cross > 0 needs at least one town under towns.cross_area")
        if self.towns.val_area and self.splits.val == 0:
            raise ValueError("towns.val_area holds validation towns but splits.val is 0")
        if self.split_layout.val_share + self.split_layout.test_share >= 1.0:
            raise ValueError("split_layout.val_share + test_share must stay below 1")
        return self

    def resolved(self) -> dict:
        """The fully resolved scenario (every default filled in), as stored in dataset.json."""
        return self.model_dump(mode="json")


def assets_dirs_from(data, folder: Path):
    """The scenario mapping with each town's relative `assets_dir` made absolute against the
    scenario file's folder (where a user keeps the assets beside the scenario)."""
    towns = data.get("towns") if isinstance(data, dict) else None
    if not isinstance(towns, dict):
        return data
    for group in towns.values():
        for entry in group if isinstance(group, list) else ():
            p = entry.get("assets_dir") if isinstance(entry, dict) else None
            if isinstance(p, str) and p and not Path(p).expanduser().is_absolute():
                entry["assets_dir"] = str((folder / p).resolve())
    return data


def load_scenario(path: str | Path, seed: int | None = None,
                  overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario; `seed` overrides its seed (the CLI's --seed), `overrides`
    any dotted keys (experiments). A town's relative `assets_dir` is taken from the scenario
    file's folder."""
    data = load_yaml(path)
    if isinstance(data, dict) and (seed is not None or overrides):
        data = apply_overrides(data, {**(overrides or {}), **({} if seed is None else
                                                             {"seed": seed})}, str(path))
    data = assets_dirs_from(data, Path(path).resolve().parent)
    return validate(Scenario, data, str(path))


__all__ = ["Scenario", "load_scenario", "ConfigError", "SPLITS", "CITIES", "CITY_MPP"]
