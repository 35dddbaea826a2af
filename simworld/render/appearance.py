"""Scenario knobs for how a capture looks (sun, colour shift, season, textures, shadows).

`AppearanceConfig` holds ranges; `sample_appearance` draws one concrete `Appearance` per capture
from a numpy Generator (deterministic given its state). The defaults make the satellite capture
look like another time and season than the ground capture (different sun, a global colour
shift, other tree colours), which is the realistic gap the cross-view task has to bridge.
Appearance only ever changes RGB: depth, height and labels are independent of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from simworld.config import StrictModel

Range = tuple[float, float]
Season = Literal["summer", "autumn", "winter", "spring"]

# Multiplicative RGB tints for the tree class per season (why: crowns are what changes most).
SEASON_TINTS: dict[str, tuple[float, float, float]] = {
    "summer": (1.0, 1.0, 1.0),
    "spring": (1.05, 1.15, 0.9),
    "autumn": (1.9, 1.05, 0.45),
    "winter": (1.35, 1.2, 1.25),
}


def _check_range(r: Range, name: str, lo: float | None = None, hi: float | None = None) -> None:
    if r[0] > r[1]:
        raise ValueError(f"{name} range must be (low, high) with low <= high, got {r}")
    if lo is not None and r[0] < lo or hi is not None and r[1] > hi:
        raise ValueError(f"{name} range {r} must lie within [{lo}, {hi}]")


class ViewAppearanceConfig(StrictModel):
    """Ranges for one view kind (ground or satellite)."""
    sun_azimuth_deg: Range = (0.0, 360.0)      # CCW from east, where the light comes from
    sun_elevation_deg: Range = (25.0, 70.0)
    sun_intensity: Range = (0.6, 0.85)         # diffuse strength of the directional light
    ambient: Range = (0.4, 0.55)
    rgb_gain: tuple[Range, Range, Range] = ((0.95, 1.05), (0.95, 1.05), (0.95, 1.05))
    rgb_offset: tuple[Range, Range, Range] = ((-0.02, 0.02), (-0.02, 0.02), (-0.02, 0.02))
    seasons: tuple[Season, ...] = ("summer",)
    # RGB of void pixels (sky; beyond the town). Labels and depth mark void, not this colour.
    sky_rgb: tuple[float, float, float] = (0.62, 0.74, 0.88)

    @model_validator(mode="after")
    def _ranges(self):
        _check_range(self.sun_azimuth_deg, "sun_azimuth_deg")
        _check_range(self.sun_elevation_deg, "sun_elevation_deg", 1.0, 90.0)
        _check_range(self.sun_intensity, "sun_intensity", 0.0, 2.0)
        _check_range(self.ambient, "ambient", 0.0, 1.0)
        for r in self.rgb_gain:
            _check_range(r, "rgb_gain", 0.0, 3.0)
        for r in self.rgb_offset:
            _check_range(r, "rgb_offset", -1.0, 1.0)
        if not self.seasons:
            raise ValueError("seasons must list at least one season")
        return self


def _satellite_default() -> ViewAppearanceConfig:
    # Satellite imagery: high sun, hazier (lower contrast, bluish), other season.
    return ViewAppearanceConfig(
        sun_elevation_deg=(45.0, 80.0),
        sun_intensity=(0.5, 0.8),
        ambient=(0.35, 0.5),
        rgb_gain=((0.8, 1.0), (0.85, 1.05), (0.9, 1.15)),
        rgb_offset=((0.0, 0.06), (0.0, 0.06), (0.02, 0.09)),
        seasons=("autumn", "winter", "spring"),
        sky_rgb=(0.0, 0.0, 0.0),   # beyond the town: no imagery
    )


class AppearanceConfig(StrictModel):
    ground: ViewAppearanceConfig = Field(default_factory=ViewAppearanceConfig)
    satellite: ViewAppearanceConfig = Field(default_factory=_satellite_default)
    textures: bool = True
    shadows: bool = False   # ~4x render cost with MuJoCo (notes/rendering.md)


@dataclass(frozen=True)
class Appearance:
    """Concrete values for one capture."""
    sun_azimuth: float = np.deg2rad(135.0)       # radians, CCW from east (direction TO the sun)
    sun_elevation: float = np.deg2rad(50.0)      # radians above the horizon
    sun_intensity: float = 0.75
    ambient: float = 0.3
    rgb_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    rgb_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)   # added after gain, in [0, 1] units
    season: str = "summer"
    textures: bool = True
    shadows: bool = False
    sky_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def light_dir(self) -> np.ndarray:
        """(3,) unit direction the light travels (from the sun to the ground), world frame."""
        ce = np.cos(self.sun_elevation)
        to_sun = np.array([ce * np.cos(self.sun_azimuth), ce * np.sin(self.sun_azimuth),
                           np.sin(self.sun_elevation)])
        return -to_sun

    @property
    def tree_tint(self) -> np.ndarray:
        return np.asarray(SEASON_TINTS[self.season], float)

    def material_key(self) -> tuple:
        """What changes model colours/materials (the rest is lights or post-processing)."""
        return (self.season, self.textures)


def _u(rng: np.random.Generator, r: Range) -> float:
    return float(r[0] + (r[1] - r[0]) * rng.random())


def sample_appearance(cfg: AppearanceConfig, view: str, rng: np.random.Generator) -> Appearance:
    """One capture's appearance for view 'ground' or 'satellite'. Always draws the same number
    of random values, so later draws from `rng` do not depend on the config."""
    if view not in ("ground", "satellite"):
        raise ValueError(f"view must be 'ground' or 'satellite', got {view!r}")
    v = cfg.ground if view == "ground" else cfg.satellite
    az = np.deg2rad(_u(rng, v.sun_azimuth_deg))
    el = np.deg2rad(_u(rng, v.sun_elevation_deg))
    inten = _u(rng, v.sun_intensity)
    amb = _u(rng, v.ambient)
    gain = tuple(_u(rng, r) for r in v.rgb_gain)
    off = tuple(_u(rng, r) for r in v.rgb_offset)
    season = v.seasons[int(rng.integers(len(v.seasons)))]
    return Appearance(float(az), float(el), inten, amb, gain, off, season, cfg.textures,
                      cfg.shadows, tuple(float(c) for c in v.sky_rgb))


def apply_color_shift(rgb: np.ndarray, app: Appearance, void: np.ndarray | None = None) -> np.ndarray:
    """Global per-channel gain/offset on an (H, W, 3) uint8 image (one 256-entry table per
    channel, cv2.LUT: exact and fast); void pixels (H, W) bool get sky_rgb."""
    gain = np.asarray(app.rgb_gain, np.float64)
    off = np.asarray(app.rgb_offset, np.float64) * 255.0
    if np.all(gain == 1.0) and np.all(off == 0.0):
        out = rgb.copy()
    else:
        x = np.arange(256, dtype=np.float64)[:, None]
        lut = np.clip(np.floor(x * gain + off + 0.5), 0, 255).astype(np.uint8)  # (256, 3)
        out = cv2.LUT(np.ascontiguousarray(rgb), lut.reshape(256, 1, 3))
    if void is not None and void.any():
        # out[void] = sky's bytes as two masked cv2 ops in place (zero, then add the sky:
        # exact, no saturation from 0): 0.2 ms on a 1240x376 view with 40 % sky, against
        # 2.6 ms for cv2.copyTo from a filled sky image and 3.9 ms for boolean indexing
        mask = np.ascontiguousarray(void, dtype=bool).view(np.uint8)
        sky = [int(v) for v in np.round(np.asarray(app.sky_rgb) * 255.0).astype(np.uint8)]
        cv2.bitwise_and(out, 0, dst=out, mask=mask)
        cv2.add(out, (*sky, 0), dst=out, mask=mask)
    return out
