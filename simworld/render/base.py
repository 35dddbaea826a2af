"""Backend-neutral renderer interface and the `Views` every render returns.

A backend implements two primitives, a perspective render with a square-pixel symmetric
frustum (`_render_perspective`) and a straight-down orthographic render (`_render_top`);
`Renderer` turns them into every camera model: a pinhole directly, any other ground camera
(equirect panoramas, fisheyes: central cameras with range depth) from six cube faces by
`simworld.render.cubemap`, the same way for every backend; ortho from the top render.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from simworld.geometry import EquirectCamera, GroundCamera, OrthoCamera, PinholeCamera
from simworld.render.appearance import Appearance, apply_color_shift
from simworld.render.cubemap import FACE_ROTATIONS, CubeRemap
from simworld.scene import Scene, SceneObject


@dataclass
class Views:
    """One capture. Void pixels (nothing hit) are 0 in depth, semantic and instance.

    rgb: (H, W, 3) uint8 (None if not requested); depth: (H, W) float32 metres: z-depth
    (pinhole), range (equirect, fisheye) or HEIGHT = world z of the top surface (ortho);
    semantic: (H, W) uint8 class ids; instance: (H, W) uint16 instance ids.
    """
    rgb: np.ndarray | None
    depth: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray

    @property
    def void(self) -> np.ndarray:
        return self.semantic == 0


@dataclass(frozen=True)
class RenderOptions:
    max_width: int = 2048        # off-screen framebuffer size (>= any render, cube faces incl.)
    max_height: int = 2048
    znear: float = 0.05          # metres
    zfar: float = 5000.0         # metres
    shadow_size: int = 1024      # shadow map texels (only with Appearance.shadows; 2048 costs ~1.7x)
    rgb: bool = True             # render RGB at all (labels/depth are always rendered)
    cull: bool = True            # MuJoCo: skip objects wholly outside a view (same pixels;
                                 # never with shadows, whose casters may lie outside it)


@dataclass
class RawView:
    """What a backend primitive returns: rgb (H, W, 3) uint8 or None, zdepth (H, W) float64 along
    the optical axis (perspective) or from the camera plane (ortho), inst (H, W) uint16,
    cls (H, W) uint8; void pixels have inst = cls = 0 (zdepth there is undefined)."""
    rgb: np.ndarray | None
    zdepth: np.ndarray
    inst: np.ndarray
    cls: np.ndarray


def _shared_lattice_window(cams: list[OrthoCamera], max_px: int):
    """(bounding OrthoCamera, [(u0, v0): each camera's top-left pixel in it]) where `cams` share
    size and mpp, lie a whole number of pixels apart and their bounding square fits `max_px`
    pixels; None otherwise (also for fewer than two cameras)."""
    if len(cams) < 2:
        return None
    c0 = cams[0]
    if any(c.size != c0.size or c.mpp != c0.mpp for c in cams):
        return None
    corners = np.array([c0.project(c.unproject(np.zeros(2))) for c in cams])   # (N, 2), c0 px
    whole = np.round(corners)
    if np.abs(corners - whole).max() > 1e-6:
        return None
    lo = whole.min(axis=0)
    side = int((whole.max(axis=0) - lo).max()) + c0.size
    if side > max_px:
        return None
    center = c0.unproject(lo + side / 2.0)
    bounding = OrthoCamera(side, c0.mpp, (float(center[0]), float(center[1])))
    return bounding, [(int(u), int(v)) for u, v in whole - lo]


def check_square_centred(cam: PinholeCamera) -> float:
    """Vertical field of view (radians) of a square-pixel, centred-principal-point K.

    Raises ValueError for any other K rather than render it wrong."""
    K = np.asarray(cam.K, float)
    fx, fy, s, cx, cy = K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]
    tol = 1e-6 * max(cam.width, cam.height)
    if abs(fx - fy) > 1e-9 * fx or abs(s) > 1e-12 or abs(cx - cam.width / 2) > tol \
            or abs(cy - cam.height / 2) > tol or K[2, 2] != 1.0 or np.any(K[2, :2] != 0):
        raise ValueError("renderers support only square pixels (fx == fy, no skew) with the "
                         f"principal point at the image centre (W/2, H/2); got K={K.tolist()}.")
    return float(2.0 * np.arctan(cam.height / (2.0 * fy)))


class Renderer(ABC):
    """Renders a `Scene` into SPEC camera models. Use as a context manager or call `close()`.

    Transient objects (vehicles) can be re-placed per capture without a rebuild:
    `move_objects({instance_id: T_world_obj})` and `set_transients(objects)`.
    """

    backend: str = "?"

    def __init__(self, scene: Scene, options: RenderOptions | None = None):
        self.scene = scene
        self.options = options or RenderOptions()
        self._cube = {}

    # --- backend primitives -----------------------------------------------------------------
    @abstractmethod
    def _render_perspective(self, width: int, height: int, fovy: float, T_world_cam: np.ndarray,
                            appearance: Appearance | None) -> RawView:
        """Symmetric frustum, square pixels; T_world_cam in the OpenCV camera convention."""

    @abstractmethod
    def _render_top(self, cam: OrthoCamera, z_cam: float, appearance: Appearance | None) -> RawView:
        """Orthographic, looking straight down from height z_cam, north up."""

    @abstractmethod
    def _render_top_rgb(self, cam: OrthoCamera, z_cam: float,
                        appearance: Appearance) -> tuple[np.ndarray, np.ndarray]:
        """`_render_top`'s lit RGB pass alone: (rgb (H, W, 3) uint8, void (H, W) bool)."""

    @abstractmethod
    def move_objects(self, transforms: dict[int, np.ndarray]) -> None:
        """Re-place transient objects: {instance_id: (4, 4) T_world_obj}."""

    @abstractmethod
    def set_transients(self, objects: list[SceneObject]) -> None:
        """Show exactly these transient objects (by instance id, at their T_world_obj); other
        transients are hidden. Unknown ids are added (may cost a rebuild, once)."""

    def reset_transients(self) -> None:
        """Back to the scene's own transients (the satellite capture's vehicles)."""
        self.set_transients(self.scene.transient_objects)

    @abstractmethod
    def close(self) -> None: ...

    def __del__(self):
        try:  # GL contexts are scarce: free them even if the caller forgot close()
            self.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # --- camera models ------------------------------------------------------------------------
    def _want_rgb(self, appearance):
        return self.options.rgb and appearance is not None

    def render_pinhole(self, cam: PinholeCamera, T_world_cam: np.ndarray,
                       appearance: Appearance | None) -> Views:
        """z-depth. appearance=None renders labels and depth only (rgb=None)."""
        fovy = check_square_centred(cam)
        raw = self._render_perspective(cam.width, cam.height, fovy, np.asarray(T_world_cam, float),
                                       appearance if self._want_rgb(appearance) else None)
        return self._finish(raw, raw.zdepth, appearance)

    def render_ground(self, cam: GroundCamera, T_world_cam: np.ndarray,
                      appearance: Appearance | None) -> Views:
        """Any ground camera: depth of its `depth_kind` (z-depth for a pinhole, else range)."""
        if cam.direct_render:   # a pinhole: one perspective render
            return self.render_pinhole(cam, T_world_cam, appearance)
        return self.render_central(cam, T_world_cam, appearance)

    def render_equirect(self, cam: EquirectCamera, T_world_cam: np.ndarray,
                        appearance: Appearance | None) -> Views:
        """Range, from six cube faces of W/4 pixels (+1-pixel guard band)."""
        return self.render_central(cam, T_world_cam, appearance)

    def render_central(self, cam: GroundCamera, T_world_cam: np.ndarray,
                       appearance: Appearance | None) -> Views:
        """A central camera with range depth (its `rays()`), from six guarded cube faces."""
        if cam not in self._cube:   # cameras hash and compare by their parameters
            self._cube[cam] = CubeRemap(cam)
        cube = self._cube[cam]
        T = np.asarray(T_world_cam, float)
        app = appearance if self._want_rgb(appearance) else None
        faces = []
        for R_cam_face in FACE_ROTATIONS:
            Tf = T.copy()
            Tf[:3, :3] = T[:3, :3] @ R_cam_face
            faces.append(self._render_perspective(cube.gsize, cube.gsize, cube.fovy, Tf, app))
        rgb, rng, inst, cls = cube.assemble(faces)
        views = self._finish(RawView(rgb, rng, inst, cls), rng, appearance)
        if cube.invalid is not None and views.rgb is not None:
            views.rgb[cube.invalid] = 0   # outside the image circle: no light, not sky
        return views

    def render_ortho(self, cam: OrthoCamera, appearance: Appearance | None) -> Views:
        """Height = world z of the top surface."""
        z_cam = self._top_z() + 10.0
        raw = self._render_top(cam, z_cam, appearance if self._want_rgb(appearance) else None)
        return self._finish(raw, z_cam - raw.zdepth, appearance)

    def render_ortho_rgb(self, cam: OrthoCamera, appearance: Appearance) -> np.ndarray:
        """`render_ortho(cam, appearance).rgb` without the label pass, for views whose labels
        nobody keeps (the semi-positive tiles): (H, W, 3) uint8, the same bytes."""
        if not self.options.rgb:
            raise ValueError("render_ortho_rgb needs RenderOptions.rgb")
        rgb, void = self._render_top_rgb(cam, self._top_z() + 10.0, appearance)
        return apply_color_shift(rgb, appearance, void)

    def render_ortho_rgb_tiles(self, cams: list[OrthoCamera],
                               appearance: Appearance) -> list[np.ndarray]:
        """`render_ortho_rgb` of each camera, cropped from ONE render of their bounding tile
        where that is exact geometry: the same size and mpp, centres a whole number of pixels
        apart (VIGOR's semi-positives, half a tile from each other), and a bounding tile that
        fits the framebuffer; one render each otherwise. A crop puts every surface on the same
        pixels as a render of its own. Its shading agrees to 1 level with pyrender; MuJoCo's
        lighting depends on where the camera is (above the rendered tile's centre), so there it
        differs by a few levels (mean |diff| 0.3-0.5 of 255 on vigor-like towns;
        tests/test_render.py). Returns (S, S, 3) uint8 per camera."""
        window = _shared_lattice_window(cams, min(self.options.max_width,
                                                   self.options.max_height))
        if window is None:
            return [self.render_ortho_rgb(c, appearance) for c in cams]
        bounding, offsets = window
        rgb = self.render_ortho_rgb(bounding, appearance)
        S = cams[0].size
        return [np.ascontiguousarray(rgb[v:v + S, u:u + S]) for u, v in offsets]

    # --- helpers ------------------------------------------------------------------------------
    @abstractmethod
    def _top_z(self) -> float:
        """Highest world z of any object that can be shown."""

    @staticmethod
    def _finish(raw: RawView, depth: np.ndarray, appearance: Appearance | None) -> Views:
        void = raw.inst == 0
        d = np.where(void, 0.0, depth).astype(np.float32)
        sem = np.where(void, 0, raw.cls).astype(np.uint8)
        rgb = None
        if raw.rgb is not None and appearance is not None:
            rgb = apply_color_shift(raw.rgb, appearance, void)
        return Views(rgb, d, sem, raw.inst.astype(np.uint16))
