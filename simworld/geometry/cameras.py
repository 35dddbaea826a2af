"""The three camera models of SPEC section 1, written once for numpy and torch.

Pixel convention everywhere: continuous (u, v), u right, v down, pixel (i, j) covers
[i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5). Camera frame is OpenCV
(x right, y down, z forward). Every function broadcasts over leading dimensions and returns
arrays of the library it was given (numpy in, numpy out; torch in, torch out, gradients kept).

- pinhole: u = fx X/Z + cx, depth = z-depth.
- equirect: width = 2 height, u = W/2 looks along +z, u grows turning right, depth = range.
- ortho: north-up satellite tile of `size` pixels, `mpp` metres per pixel, world centre `center`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simworld.geometry._array import as_array, xp

# ---------------------------------------------------------------------------------------------
# pinhole


def pinhole_project(points_cam, K):
    """Camera-frame points to pixels.

    points_cam: (..., 3); K: (..., 3, 3) broadcastable against the leading dims of points_cam.
    Returns (uv (..., 2), z (...)). Points behind the camera get meaningless uv: mask by z > 0.
    """
    ns = xp(points_cam, K)
    X, Y, Z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    safe = ns.clip(Z, 1e-9, None) if ns.name == "numpy" else ns.clip(Z, min=1e-9)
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


def scale_intrinsics(K, sx: float, sy: float):
    """K for an image resized by (sx, sy). Exact under the continuous pixel convention."""
    S = as_array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]], K)
    return S @ K


# ---------------------------------------------------------------------------------------------
# equirect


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


# ---------------------------------------------------------------------------------------------
# ortho (satellite)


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


# ---------------------------------------------------------------------------------------------
# pixel grids and grid_sample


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


# ---------------------------------------------------------------------------------------------
# camera objects: the same math bound to stored parameters (what meta.json records)


@dataclass(frozen=True)
class PinholeCamera:
    width: int
    height: int
    K: np.ndarray  # (3, 3) for this image size

    model = "pinhole"

    def project(self, points_cam):
        return pinhole_project(points_cam, as_array(self.K, points_cam))

    def unproject(self, uv, depth):
        return pinhole_unproject(uv, depth, as_array(self.K, uv))

    def rays(self):
        """(H, W, 3) camera-frame directions with z = 1 through every pixel centre."""
        return pinhole_unproject(pixel_centers(self.width, self.height), 1.0, self.K)

    def resized(self, width: int, height: int) -> "PinholeCamera":
        K = scale_intrinsics(np.asarray(self.K, float), width / self.width, height / self.height)
        return PinholeCamera(width, height, K)

    def to_meta(self) -> dict:
        return {"model": self.model, "width": self.width, "height": self.height,
                "K": np.asarray(self.K, float).tolist()}


@dataclass(frozen=True)
class EquirectCamera:
    width: int
    height: int

    model = "equirect"

    def __post_init__(self):
        if self.width != 2 * self.height:
            raise ValueError(f"equirect width must be 2 x height, got {self.width}x{self.height}")

    def project(self, points_cam):
        return equirect_project(points_cam, self.width, self.height)

    def unproject(self, uv, rng):
        return equirect_unproject(uv, rng, self.width, self.height)

    def rays(self):
        """(H, W, 3) unit camera-frame rays through every pixel centre."""
        return equirect_rays(pixel_centers(self.width, self.height), self.width, self.height)

    def resized(self, width: int, height: int) -> "EquirectCamera":
        return EquirectCamera(width, height)

    def to_meta(self) -> dict:
        return {"model": self.model, "width": self.width, "height": self.height}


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


def ground_camera_from_meta(meta: dict):
    """PinholeCamera or EquirectCamera from a meta.json `ground` block."""
    if meta["model"] == "pinhole":
        return PinholeCamera(int(meta["width"]), int(meta["height"]), np.asarray(meta["K"], float))
    if meta["model"] == "equirect":
        return EquirectCamera(int(meta["width"]), int(meta["height"]))
    raise ValueError(f"unknown ground camera model {meta['model']!r}; expected pinhole or equirect")


def ortho_camera_from_meta(meta: dict) -> OrthoCamera:
    return OrthoCamera(int(meta["size"]), float(meta["mpp"]), tuple(float(c) for c in meta["center"]))
