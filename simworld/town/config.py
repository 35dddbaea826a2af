"""Town generator configuration: style, size, layout, vegetation, vehicle and terrain knobs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from simworld.config import StrictModel


class TownConfig(StrictModel):
    """One procedural town. Everything else is drawn from (config, seed)."""
    style: Literal["suburb", "downtown", "village"] = "suburb"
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
    physics: bool = True                                     # settle vehicles with MuJoCo
