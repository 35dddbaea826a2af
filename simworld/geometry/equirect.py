"""The equirect panorama (SPEC section 1): width = 2 height, u = W/2 looks along +z, u grows
turning right, depth = range; the image wraps in u."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from simworld.geometry._array import xp
from simworld.geometry.base import GroundCamera


def equirect_rays(uv, width: int, height: int):
    """Unit rays (camera frame) through equirect pixel positions. uv: (..., 2) -> (..., 3)."""
    ns = xp(uv)
    lam = 2.0 * ns.pi * (uv[..., 0] / width - 0.5)
    phi = ns.pi * (0.5 - uv[..., 1] / height)
    cphi = ns.cos(phi)
    return ns.stack([cphi * ns.sin(lam), -ns.sin(phi), cphi * ns.cos(lam)], axis=-1)


def equirect_unproject(uv, rng, width: int, height: int):
    """Equirect pixels with range (Euclidean distance) to camera-frame points (..., 3)."""
    return equirect_rays(uv, width, height) * rng[..., None]


def equirect_project(points_cam, width: int, height: int):
    """Camera-frame points to equirect pixels. Returns (uv (..., 2) with u in [0, W), range (...))."""
    ns = xp(points_cam)
    X, Y, Z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    rng = ns.sqrt(X * X + Y * Y + Z * Z)
    lam = ns.atan2(X, Z)
    phi = ns.atan2(-Y, ns.sqrt(X * X + Z * Z))  # atan2 stays exact near the poles, asin does not
    u = ns.remainder(width * (lam / (2.0 * ns.pi) + 0.5), float(width))
    v = height * (0.5 - phi / ns.pi)
    return ns.stack([u, v], axis=-1), rng


@dataclass(frozen=True, eq=False)
class EquirectCamera(GroundCamera):
    width: int
    height: int

    model: ClassVar[str] = "equirect"
    depth_kind: ClassVar[str] = "range"
    wraps: ClassVar[bool] = True

    def __post_init__(self):
        if self.width != 2 * self.height:
            raise ValueError(f"equirect images must be 2:1 (width = 2 x height), got "
                             f"{self.width}x{self.height}")

    def project(self, points_cam):
        return equirect_project(points_cam, self.width, self.height)

    def unproject(self, uv, rng):
        return equirect_unproject(uv, rng, self.width, self.height)

    def rays_at(self, uv):
        return equirect_rays(uv, self.width, self.height)

    def in_view(self, points_cam):
        uv, rng = self.project(points_cam)
        return uv, rng, rng > 1e-6

    def mirrors_exactly(self) -> bool:
        """Column u looks along azimuth 2 pi (u / W - 1/2): u -> W - u is azimuth -> -azimuth."""
        return True

    @property
    def px_per_rad(self) -> float:
        """Angular resolution: W pixels over 2 pi."""
        return self.width / (2.0 * np.pi)

    def resized(self, width: int, height: int) -> "EquirectCamera":
        return EquirectCamera(width, height)

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float | None = None) -> "EquirectCamera":
        return cls(width, height)   # always 360 x 180 degrees

    def to_meta(self) -> dict:
        return {"model": self.model, "width": self.width, "height": self.height}

    @classmethod
    def meta_problem(cls, meta: dict, name: str = "ground") -> str | None:
        if "K" in meta:
            return f"'{name}.K' belongs to pinhole cameras only (SPEC section 1)"
        w, h = meta["width"], meta["height"]
        return None if w == 2 * h else f"equirect ground size {w}x{h} must be 2:1"

    @classmethod
    def from_meta(cls, meta: dict) -> "EquirectCamera":
        return cls(int(meta["width"]), int(meta["height"]))
