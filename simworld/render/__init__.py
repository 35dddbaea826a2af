"""The render layer: Scene -> RGB, depth/height, semantic and instance images per camera model.

Importing this package chooses the off-screen GL platform (EGL, else OSMesa; see `gl.py`)
BEFORE mujoco/pyrender/OpenGL are imported, so import `simworld.render` before those modules.

    from simworld.render import make_renderer, AppearanceConfig, sample_appearance
    with make_renderer(scene) as r:                      # MuJoCo backend (default)
        app = sample_appearance(AppearanceConfig(), "ground", rng)
        v = r.render_equirect(EquirectCamera(512, 256), T_world_cam, app)
        v.rgb, v.depth, v.semantic, v.instance
"""

from __future__ import annotations

from simworld.render.gl import GLPlatform, chosen_platform, select_platform

PLATFORM: GLPlatform = select_platform()

from simworld.render.appearance import Appearance, AppearanceConfig, ViewAppearanceConfig, sample_appearance  # noqa: E402
from simworld.render.base import Renderer, RenderOptions, Views  # noqa: E402
from simworld.render.cubemap import framebuffer_px  # noqa: E402

BACKENDS = ("mujoco", "pyrender")


def make_renderer(scene, backend: str = "mujoco", options: RenderOptions | None = None) -> Renderer:
    """A renderer for `scene`. backend: 'mujoco' (fast, default) or 'pyrender'."""
    if backend == "mujoco":
        from simworld.render.mujoco_backend import MujocoRenderer
        return MujocoRenderer(scene, options)
    if backend == "pyrender":
        from simworld.render.pyrender_backend import PyrenderRenderer
        return PyrenderRenderer(scene, options)
    raise ValueError(f"unknown render backend {backend!r}; expected one of {BACKENDS}.")


__all__ = ["Appearance", "AppearanceConfig", "ViewAppearanceConfig", "sample_appearance",
           "Renderer", "RenderOptions", "Views", "make_renderer", "BACKENDS", "PLATFORM",
           "GLPlatform", "chosen_platform", "select_platform", "framebuffer_px"]
