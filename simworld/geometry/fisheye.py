"""The equidistant fisheye (SPEC section 1): a ray at angle theta from the axis lands at radius
f theta; depth = range; pixels beyond fov / 2 see nothing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from simworld.geometry._array import xp
from simworld.geometry.base import GroundCamera, WithIntrinsics, _lead


def fisheye_project(points_cam, K):
    """Camera-frame points to equidistant-fisheye pixels: the ray at angle theta from the optical
    axis lands at K [theta x / r, theta y / r, 1] (r = |(x, y)|). Returns (uv (..., 2), range,
    theta (...))."""
    ns = xp(points_cam, K)
    X, Y, Z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    r = ns.sqrt(X * X + Y * Y)
    theta = ns.atan2(r, Z)
    safe = ns.clip_min(r, 1e-12)
    s = theta / safe
    x, y = X * s, Y * s
    u = K[..., 0, 0] * x + K[..., 0, 1] * y + K[..., 0, 2]
    v = K[..., 1, 1] * y + K[..., 1, 2]
    return ns.stack([u, v], axis=-1), ns.sqrt(r * r + Z * Z), theta


def fisheye_rays(uv, K):
    """Unit camera-frame rays through equidistant-fisheye pixels. Returns (rays (..., 3),
    theta (...))."""
    ns = xp(uv, K)
    y = (uv[..., 1] - K[..., 1, 2]) / K[..., 1, 1]
    x = (uv[..., 0] - K[..., 0, 2] - K[..., 0, 1] * y) / K[..., 0, 0]
    theta = ns.sqrt(x * x + y * y)
    safe = ns.clip_min(theta, 1e-12)
    s = ns.where(theta > 1e-12, ns.sin(theta) / safe, ns.ones_like(theta))
    return ns.stack([x * s, y * s, ns.cos(theta)], axis=-1), theta


MAX_FISHEYE_FOV_DEG = 200.0   # SPEC section 1


@dataclass(frozen=True, eq=False)
class FisheyeCamera(WithIntrinsics, GroundCamera):
    """Equidistant fisheye (SPEC section 1; OpenCV's fisheye model with k1..k4 = 0): a ray at
    angle theta from the optical axis and azimuth psi lands at (cx + f theta cos psi,
    cy + f theta sin psi); depth is the range. Pixels beyond fov_deg / 2 from the axis see
    nothing (void, depth 0). Held as K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] (a resized copy may
    have fx != fy; meta.json stores f, cx, cy, fov_deg of square pixels)."""

    width: int
    height: int
    K: np.ndarray        # (3, 3) for this image size; batched: (B, 3, 3) tensor
    fov_deg: float       # full field of view of the image circle (may exceed 180)

    model: ClassVar[str] = "fisheye"
    depth_kind: ClassVar[str] = "range"
    full_view: ClassVar[bool] = False

    @property
    def max_theta(self) -> float:
        return float(np.deg2rad(self.fov_deg) / 2.0)

    def project(self, points_cam):
        uv, rng, _ = fisheye_project(points_cam, _lead(self.K, points_cam, 2))
        return uv, rng

    def unproject(self, uv, rng):
        return self.rays_at(uv) * rng[..., None]

    def rays_at(self, uv):
        return fisheye_rays(uv, _lead(self.K, uv, 2))[0]

    def in_view(self, points_cam):
        uv, rng, theta = fisheye_project(points_cam, _lead(self.K, points_cam, 2))
        return uv, rng, (rng > 1e-6) & (theta <= self.max_theta) & self._inside(uv)

    def valid_at(self, uv):
        return fisheye_rays(uv, _lead(self.K, uv, 2))[1] <= self.max_theta

    @property
    def px_per_rad(self) -> float:
        """Finest angular resolution: along the rim of the image circle, f theta / sin(theta)
        pixels per radian (f at the centre)."""
        f, t = float(np.asarray(self.K)[..., 0, 0].max()), min(self.max_theta, np.pi * 0.95)
        return f * max(1.0, t / np.sin(t))

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float) -> "FisheyeCamera":
        """Square pixels, principal point at the image centre, the image circle of `fov_deg`
        spanning the width (inscribed in a square image)."""
        if not 0 < fov_deg <= MAX_FISHEYE_FOV_DEG:
            raise ValueError(f"a fisheye camera's field of view must be in (0, "
                             f"{MAX_FISHEYE_FOV_DEG:g}] degrees, got {fov_deg}")
        f = (width / 2.0) / (np.deg2rad(fov_deg) / 2.0)
        K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
        return cls(width, height, K, float(fov_deg))

    def to_meta(self) -> dict:
        K = np.asarray(self.K, float)
        if K[0, 0] != K[1, 1] or K[0, 1] != 0:
            raise ValueError("a fisheye with non-square pixels (a resized copy) has no SPEC "
                             "meta.json form: write the camera at its own aspect")
        return {"model": self.model, "width": self.width, "height": self.height,
                "f": float(K[0, 0]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
                "fov_deg": float(self.fov_deg)}

    @classmethod
    def meta_problem(cls, meta: dict, name: str = "ground") -> str | None:
        if "K" in meta:
            return f"'{name}.K' belongs to pinhole cameras only (SPEC section 1); a fisheye has f, cx, cy"
        def number(v) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
        if not (number(meta.get("f")) and meta["f"] > 0):
            return f"'{name}.f' is {meta.get('f')!r}, expected a focal length > 0 (px per radian)"
        for k in ("cx", "cy"):
            if not number(meta.get(k)):
                return f"'{name}.{k}' is {meta.get(k)!r}, expected a finite number"
        fov = meta.get("fov_deg")
        if not (number(fov) and 0 < fov <= MAX_FISHEYE_FOV_DEG):
            return f"'{name}.fov_deg' is {fov!r}, expected a number in (0, {MAX_FISHEYE_FOV_DEG:g}]"
        return None

    @classmethod
    def from_meta(cls, meta: dict) -> "FisheyeCamera":
        f, cx, cy = float(meta["f"]), float(meta["cx"]), float(meta["cy"])
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        return cls(int(meta["width"]), int(meta["height"]), K, float(meta["fov_deg"]))
