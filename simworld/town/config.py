"""Town generator configuration: style, size, layout, vegetation, vehicle and terrain knobs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_serializer, model_validator

from simworld.assets import NAME_PATTERN, load_assets, require
from simworld.config import StrictModel

# Keys that are left out of dumps (town ids, town.json, dataset.json) while unset, so towns
# from before they existed keep their ids and bytes.
_OMITTED_WHEN_UNSET = ("assets_dir", "vehicles", "palette_jitter")


class TownConfig(StrictModel):
    """One procedural town. Everything else is drawn from (config, seed)."""
    # a town style: assets/styles/<style>.yaml (suburb, downtown, village) or one in assets_dir
    style: str = Field("suburb", pattern=NAME_PATTERN)
    size_m: float = Field(150.0, ge=60.0, le=800.0)          # side of the square town
    # 'auto' = the style's own layout (grid for suburb/downtown, radial for village)
    layout: Literal["auto", "grid", "radial"] = "auto"
    road_width_scale: float = Field(1.0, ge=0.6, le=1.6)
    building_height_scale: float = Field(1.0, ge=0.3, le=3.0)
    tree_density: float = Field(1.0, ge=0.0, le=3.0)         # scales the style's tree counts
    parking_density: float = Field(0.6, ge=0.0, le=1.0)      # share of parking slots occupied
    lane_density: float = Field(0.25, ge=0.0, le=1.0)        # share of lane slots occupied
    max_vehicle_slots: int = Field(400, ge=0, le=3000)       # cap on the settled pool
    terrain_relief_m: float = Field(1.5, ge=0.0, le=8.0)     # peak-to-mean terrain relief
    terrain_cell_m: float = Field(5.0, ge=2.0, le=20.0)      # terrain mesh / PL grid spacing
    textures: bool = True                                    # procedural textures + texcoords
    # each colour of the style and the tree kinds times a per-channel gain from [1 - a, 1 + a],
    # drawn per town (simworld/town/palette.py); unset: the style's own palette
    palette_jitter: float | None = Field(None, gt=0.0, le=0.8)
    physics: bool = True                                     # settle vehicles with MuJoCo
    # an extra asset folder (styles/, vehicles/, trees/ laid out as assets/) whose files add to
    # the shipped ones; relative to the working directory (a scenario's: to the scenario file)
    assets_dir: str | None = Field(None, min_length=1)
    # the vehicle models to use (names of vehicles/*.yaml files); unset = every model there
    vehicles: tuple[str, ...] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _assets_exist(self):
        assets = load_assets(self.assets_dir)
        require(assets, "styles", self.style, "style")
        for k, name in enumerate(self.vehicles or ()):
            require(assets, "vehicles", name, f"vehicles.{k}")
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        data = handler(self)
        for key in _OMITTED_WHEN_UNSET:
            if data.get(key, 0) is None:
                del data[key]
        return data
