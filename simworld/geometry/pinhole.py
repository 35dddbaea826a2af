"""The pinhole camera (SPEC section 1): u = fx X/Z + cx, depth = z-depth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from simworld.geometry._array import xp
from simworld.geometry.base import GroundCamera, WithIntrinsics, _lead, _meta_K


def pinhole_project(points_cam, K):
    """Camera-frame points to pixels.

    points_cam: (..., 3); K: (..., 3, 3) broadcastable against the leading dims of points_cam.
    Returns (uv (..., 2), z (...)). Points behind the camera get meaningless uv: mask by z > 0.
    """
    ns = xp(points_cam, K)
    X, Y, Z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    safe = ns.clip_min(Z, 1e-9)
    u = (K[..., 0, 0] * X + K[..., 0, 1] * Y) / safe + K[..., 0, 2]
    v = K[..., 1, 1] * Y / safe + K[..., 1, 2]
    return ns.stack([u, v], axis=-1), Z


def pinhole_unproject(uv, depth, K):
    """Pixels with z-depth to camera-frame points.

    uv: (..., 2); depth: (...) z-depth in metres; K: (..., 3, 3) broadcastable. Returns (..., 3).
    """
    ns = xp(uv, depth, K)
    y = (uv[..., 1] - K[..., 1, 2]) / K[..., 1, 1]
    x = (uv[..., 0] - K[..., 0, 2] - K[..., 0, 1] * y) / K[..., 0, 0]
    depth = depth + ns.zeros_like(x)  # a scalar depth broadcasts to every pixel
    return ns.stack([x * depth, y * depth, depth], axis=-1)


def pinhole_intrinsics(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """Square-pixel K with the principal point at the image centre (cx = W/2, SPEC convention)."""
    f = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class PinholeCamera(WithIntrinsics, GroundCamera):
    width: int
    height: int
    K: np.ndarray  # (3, 3) for this image size; batched: (B, 3, 3) tensor

    model: ClassVar[str] = "pinhole"
    depth_kind: ClassVar[str] = "z"
    direct_render: ClassVar[bool] = True

    def project(self, points_cam):
        return pinhole_project(points_cam, _lead(self.K, points_cam, 2))

    def unproject(self, uv, depth):
        return pinhole_unproject(uv, depth, _lead(self.K, uv, 2))

    def rays_at(self, uv):
        return pinhole_unproject(uv, 1.0, _lead(self.K, uv, 2))

    def in_view(self, points_cam):
        uv, z = self.project(points_cam)
        return uv, z, (z > 1e-6) & self._inside(uv)

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float) -> "PinholeCamera":
        if not 0 < fov_deg < 170:
            raise ValueError(f"a pinhole camera's horizontal field of view must be in (0, 170) "
                             f"degrees, got {fov_deg}")
        return cls(width, height, pinhole_intrinsics(width, height, fov_deg))

    def to_meta(self) -> dict:
        return {"model": self.model, "width": self.width, "height": self.height,
                "K": np.asarray(self.K, float).tolist()}

    @classmethod
    def meta_problem(cls, meta: dict, name: str = "ground") -> str | None:
        return _meta_K(meta, name)[1]

    @classmethod
    def from_meta(cls, meta: dict) -> "PinholeCamera":
        return cls(int(meta["width"]), int(meta["height"]), np.asarray(meta["K"], float))
