"""The camera models of SPEC section 1 (pinhole, equirect, fisheye, ortho), written once
for numpy and torch.

Pixel convention everywhere: continuous (u, v), u right, v down, pixel (i, j) covers
[i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5). Camera frame is OpenCV
(x right, y down, z forward). Every function broadcasts over leading dimensions and returns
arrays of the library it was given (numpy in, numpy out; torch in, torch out, gradients kept).

- pinhole: u = fx X/Z + cx, depth = z-depth.
- equirect: width = 2 height, u = W/2 looks along +z, u grows turning right, depth = range.
- fisheye: equidistant, r = theta in K-normalised coordinates, depth = range; pixels with
  theta > fov / 2 see nothing (void).
- ortho: north-up satellite tile of `size` pixels, `mpp` metres per pixel, world centre `center`.

Ground cameras are objects with one protocol (`GroundCamera`): project / unproject / rays_at /
in_view, `depth_kind` ('z' or 'range'), `wraps` (periodic in u), `resized`, the meta.json round
trip, and batching (`stack_cameras`: parameters as tensors with a leading batch dim, the form
the model reads from a batch). `GROUND_CAMERAS` is their registry: adding a camera model is a
class here and an entry there.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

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
# fisheye (equidistant)


def fisheye_project(points_cam, K):
    """Camera-frame points to equidistant-fisheye pixels: the ray at angle theta from the optical
    axis lands at K [theta x / r, theta y / r, 1] (r = |(x, y)|). Returns (uv (..., 2), range,
    theta (...))."""
    ns = xp(points_cam, K)
    X, Y, Z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    r = ns.sqrt(X * X + Y * Y)
    theta = ns.atan2(r, Z)
    safe = ns.clip(r, 1e-12, None) if ns.name == "numpy" else ns.clip(r, min=1e-12)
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
    safe = ns.clip(theta, 1e-12, None) if ns.name == "numpy" else ns.clip(theta, min=1e-12)
    s = ns.where(theta > 1e-12, ns.sin(theta) / safe, ns.ones_like(theta))
    return ns.stack([x * s, y * s, ns.cos(theta)], axis=-1), theta


# ---------------------------------------------------------------------------------------------
# camera objects: the same math bound to stored parameters (what meta.json records)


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

    @property
    def batch_size(self) -> int | None:
        """B of a batched camera, None for a single one."""
        return None

    def index(self, idx) -> "GroundCamera":
        """The cameras of batch rows `idx`."""
        return self

    def to(self, device) -> "GroundCamera":
        return self

    def _identity(self) -> tuple:
        K = getattr(self, "K", None)
        return (self.model, self.width, self.height, getattr(self, "fov_deg", None),
                None if K is None else np.asarray(K, float).tolist())

    def __eq__(self, other) -> bool:   # parameters compared by value (K is an array)
        return type(self) is type(other) and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(repr(self._identity()))


def _index_K(cam, idx):
    return replace(cam, K=cam.K[idx])


def _K_to(cam, device):
    return replace(cam, K=cam.K.to(device))


@dataclass(frozen=True, eq=False)
class PinholeCamera(GroundCamera):
    width: int
    height: int
    K: np.ndarray  # (3, 3) for this image size; batched: (B, 3, 3) tensor

    model: ClassVar[str] = "pinhole"
    depth_kind: ClassVar[str] = "z"

    def project(self, points_cam):
        return pinhole_project(points_cam, _lead(self.K, points_cam, 2))

    def unproject(self, uv, depth):
        return pinhole_unproject(uv, depth, _lead(self.K, uv, 2))

    def rays_at(self, uv):
        return pinhole_unproject(uv, 1.0, _lead(self.K, uv, 2))

    def in_view(self, points_cam):
        uv, z = self.project(points_cam)
        return uv, z, (z > 1e-6) & self._inside(uv)

    def resized(self, width: int, height: int) -> "PinholeCamera":
        K = scale_intrinsics(np.asarray(self.K, float), width / self.width, height / self.height)
        return PinholeCamera(width, height, K)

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

    @property
    def batch_size(self):
        return self.K.shape[0] if self.K.ndim == 3 else None

    index, to = _index_K, _K_to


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
        w, h = meta["width"], meta["height"]
        return None if w == 2 * h else f"equirect ground size {w}x{h} must be 2:1"

    @classmethod
    def from_meta(cls, meta: dict) -> "EquirectCamera":
        return cls(int(meta["width"]), int(meta["height"]))


MAX_FISHEYE_FOV_DEG = 200.0   # SPEC section 1


@dataclass(frozen=True, eq=False)
class FisheyeCamera(GroundCamera):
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

    def resized(self, width: int, height: int) -> "FisheyeCamera":
        K = scale_intrinsics(np.asarray(self.K, float), width / self.width, height / self.height)
        return FisheyeCamera(width, height, K, self.fov_deg)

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

    @property
    def batch_size(self):
        return self.K.shape[0] if self.K.ndim == 3 else None

    index, to = _index_K, _K_to


# The registry of ground camera models: meta.json's / the scenario's `model` -> class.
GROUND_CAMERAS: dict[str, type[GroundCamera]] = {
    c.model: c for c in (PinholeCamera, EquirectCamera, FisheyeCamera)}


def ground_camera_class(model: str) -> type[GroundCamera]:
    if model not in GROUND_CAMERAS:
        raise ValueError(f"unknown ground camera model {model!r}; expected one of "
                         f"{', '.join(GROUND_CAMERAS)}")
    return GROUND_CAMERAS[model]


def ground_camera_from_meta(meta: dict) -> GroundCamera:
    """The camera of a meta.json `ground` block."""
    return ground_camera_class(meta["model"]).from_meta(meta)


def ground_camera_from_fov(model: str, width: int, height: int, fov_deg: float) -> GroundCamera:
    """A camera of `model` with square pixels and a centred principal point (scenario files)."""
    return ground_camera_class(model).from_fov(width, height, fov_deg)


def stack_cameras(cams: list[GroundCamera]) -> GroundCamera:
    """One batched camera (torch float32 parameters, leading dim B) of same-model, same-size
    cameras: what a batch carries as 'ground_camera'."""
    import torch
    first = cams[0]
    kinds = {(type(c), c.width, c.height, getattr(c, "fov_deg", None)) for c in cams}
    if len(kinds) != 1:
        raise ValueError(f"a batch mixes ground cameras {sorted(k[0].model for k in kinds)} or "
                         f"their sizes; batch one camera model and size.")
    if not hasattr(first, "K"):
        return first
    K = torch.stack([torch.as_tensor(np.asarray(c.K, np.float32)) for c in cams])
    return replace(first, K=K)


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
