"""The ground camera protocol (`GroundCamera`) and the pixel convention every camera shares:
continuous (u, v), u right, v down, pixel (i, j) covers [i, i+1) x [j, j+1), centre (i + 0.5,
j + 0.5); camera frame OpenCV (x right, y down, z forward). Each camera model is its own module
(pinhole, equirect, fisheye, ortho), written once for numpy and torch; cameras.py registers
them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from typing import ClassVar

import numpy as np

from simworld.geometry._array import as_array, xp


def pixel_centers(width: int, height: int) -> np.ndarray:
    """(H, W, 2) array of pixel centres (i + 0.5, j + 0.5) as float64."""
    u = np.arange(width, dtype=np.float64) + 0.5
    v = np.arange(height, dtype=np.float64) + 0.5
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv], axis=-1)


def pixel_to_grid(uv, width: int, height: int):
    """Pixels to `torch.grid_sample` coordinates for align_corners=False: g = 2 u / W - 1."""
    ns = xp(uv)
    return ns.stack([2.0 * uv[..., 0] / width - 1.0, 2.0 * uv[..., 1] / height - 1.0], axis=-1)


def _lead(param, like, param_dims: int):
    """`param` as an array like `like`; a batched param (B, *p) broadcasts against `like`
    (B, ..., k) as (B, 1, ..., 1, *p)."""
    a = as_array(param, like)
    if a.ndim > param_dims:
        a = a.reshape(a.shape[:1] + (1,) * (like.ndim - 2) + a.shape[1:])
    return a


def _meta_K(meta: dict, name: str):
    """The 3x3 intrinsics of a meta.json ground block, or a problem sentence."""
    try:
        K = np.asarray(meta.get("K"), float)
    except (TypeError, ValueError):
        K = None
    if K is None or K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 \
            or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
        return None, f"'{name}.K' must be a 3x3 intrinsics matrix with fx, fy > 0 and last row 0 0 1"
    return K, None


class GroundCamera:
    """What every ground camera model provides (numpy or torch; a batched camera holds its
    parameters with a leading batch dim B and takes inputs (B or 1, ..., k)).

    project(points (..., 3)) -> (uv (..., 2), depth (...)): depth of `depth_kind`.
    unproject(uv (..., 2), depth (...)) -> points (..., 3) = depth * rays_at(uv).
    rays_at(uv) -> (..., 3): z = 1 rays for 'z' depth, unit rays for 'range'.
    in_view(points (..., 3)) -> (uv, depth, visible): visible = in front / within the field
    of view and inside the image.
    valid_at(uv (..., 2)) -> (...) bool: the pixel positions see the world (inside a fisheye's
    image circle; everywhere for the others, `full_view`); valid_pixels(): at every centre.
    """

    model: ClassVar[str]
    depth_kind: ClassVar[str]           # 'z' (z-depth) or 'range' (distance from the centre)
    wraps: ClassVar[bool] = False       # periodic in u (equirect panoramas)
    full_view: ClassVar[bool] = True    # every pixel sees the world
    # rendered directly by one perspective render (a pinhole), else from cube faces
    direct_render: ClassVar[bool] = False
    width: int
    height: int

    def rays(self):
        """(H, W, 3) rays through every pixel centre (numpy)."""
        return self.rays_at(pixel_centers(self.width, self.height))

    def valid_at(self, uv):
        ns = xp(uv)
        return ns.ones_like(uv[..., 0]) > 0

    def valid_pixels(self) -> np.ndarray:
        return self.valid_at(pixel_centers(self.width, self.height))

    def _inside(self, uv):
        return (uv >= 0).all(-1) & (uv[..., 0] < self.width) & (uv[..., 1] < self.height)

    def mirrors_exactly(self) -> bool:
        """True when flipping the image left-right (pixel u -> W - u) gives this camera's image
        of the scene mirrored in the camera's y-z plane (x -> -x): what an exact mirror
        augmentation needs. False unless a model proves it."""
        return False

    @property
    def batch_size(self) -> int | None:
        """B of a batched camera, None for a single one."""
        return None

    @classmethod
    def stack(cls, cams: list["GroundCamera"]) -> "GroundCamera":
        """One batched camera of same-parameter-shape cameras (`stack_cameras`); a camera
        without per-sample parameters is its own batch."""
        return cams[0]

    def index(self, idx) -> "GroundCamera":
        """The cameras of batch rows `idx`."""
        return self

    def to(self, device) -> "GroundCamera":
        return self

    def _identity(self) -> tuple:
        """Every field by value (arrays as lists): what equality and hashing compare."""
        return (self.model,) + tuple(
            (f.name, np.asarray(getattr(self, f.name), float).tolist() if f.name == "K"
             else getattr(self, f.name)) for f in dataclasses.fields(self))

    def __eq__(self, other) -> bool:   # parameters compared by value (K is an array)
        return type(self) is type(other) and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(repr(self._identity()))


def scale_intrinsics(K, sx: float, sy: float):
    """K for an image resized by (sx, sy). Exact under the continuous pixel convention."""
    S = as_array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]], K)
    return S @ K


class WithIntrinsics:
    """For cameras whose one per-sample parameter is a K matrix (pinhole, fisheye): a batched
    camera holds K as a (B, 3, 3) tensor; resizing scales K exactly (SPEC pixel convention)."""

    @property
    def batch_size(self):
        return self.K.shape[0] if self.K.ndim == 3 else None

    def index(self, idx):
        return replace(self, K=self.K[idx])

    def to(self, device):
        return replace(self, K=self.K.to(device))

    def mirrors_exactly(self) -> bool:
        """u = fx x / z + cx (pinhole; fisheye alike, radially about (cx, cy)) maps x -> -x to
        u -> W - u exactly when there is no skew and the principal point is at u = W / 2."""
        K = np.asarray(self.K.cpu() if hasattr(self.K, "cpu") else self.K, float)
        return bool(np.all(np.abs(K[..., 0, 1]) < 1e-9)
                    and np.all(np.abs(K[..., 0, 2] - self.width / 2.0) < 1e-6 * self.width))

    def resized(self, width: int, height: int):
        K = scale_intrinsics(np.asarray(self.K, float), width / self.width, height / self.height)
        return replace(self, width=width, height=height, K=K)

    @classmethod
    def stack(cls, cams):
        """K stacked as a (B, 3, 3) float32 tensor; every other field must agree."""
        import torch  # only a batch (the model's side) needs torch
        rest = {tuple((f.name, getattr(c, f.name)) for f in dataclasses.fields(c)
                      if f.name != "K") for c in cams}
        if len(rest) != 1:
            raise ValueError(f"a batch mixes {cls.model} cameras with different parameters; "
                             f"batch one camera.")
        K = torch.stack([torch.as_tensor(np.asarray(c.K, np.float32)) for c in cams])
        return replace(cams[0], K=K)
