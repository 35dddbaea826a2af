"""The orthographic satellite camera (SPEC section 1): north-up tile of `size` pixels, `mpp` metres
per pixel, world centre `center`; u = S/2 + (x - ex) / mpp, v = S/2 - (y - ny) / mpp."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simworld.geometry._array import as_array, xp
from simworld.geometry.base import pixel_centers


def ortho_project(xy_world, center, size, mpp):
    """World (x, y) to satellite pixels. xy_world: (..., 2); center: (..., 2); size, mpp scalars
    or (...) arrays broadcastable. Returns uv (..., 2)."""
    ns = xp(xy_world, center)
    u = size / 2.0 + (xy_world[..., 0] - center[..., 0]) / mpp
    v = size / 2.0 - (xy_world[..., 1] - center[..., 1]) / mpp
    return ns.stack([u, v], axis=-1)


def ortho_unproject(uv, center, size, mpp):
    """Satellite pixels to world (x, y). Inverse of `ortho_project`."""
    ns = xp(uv, center)
    x = center[..., 0] + (uv[..., 0] - size / 2.0) * mpp
    y = center[..., 1] - (uv[..., 1] - size / 2.0) * mpp
    return ns.stack([x, y], axis=-1)


def in_central_quarter(uv, size) -> np.ndarray:
    """SPEC: |u - S/2| < S/4 and |v - S/2| < S/4."""
    ns = xp(uv)
    d = ns.abs(uv - size / 2.0)
    return (d[..., 0] < size / 4.0) & (d[..., 1] < size / 4.0)


@dataclass(frozen=True)
class OrthoCamera:
    size: int
    mpp: float
    center: tuple[float, float]

    model = "ortho"

    @property
    def extent_m(self) -> float:
        return self.size * self.mpp

    def project(self, xy_world):
        return ortho_project(xy_world, as_array(self.center, xy_world), self.size, self.mpp)

    def unproject(self, uv):
        return ortho_unproject(uv, as_array(self.center, uv), self.size, self.mpp)

    def pixel_xy(self) -> np.ndarray:
        """(S, S, 2) world (x, y) of every pixel centre."""
        return self.unproject(pixel_centers(self.size, self.size))

    def resized(self, size: int) -> "OrthoCamera":
        return OrthoCamera(size, self.mpp * self.size / size, self.center)

    def to_meta(self) -> dict:
        return {"model": self.model, "size": self.size, "mpp": float(self.mpp),
                "center": [float(self.center[0]), float(self.center[1])]}


def ortho_camera_from_meta(meta: dict) -> OrthoCamera:
    return OrthoCamera(int(meta["size"]), float(meta["mpp"]), tuple(float(c) for c in meta["center"]))
