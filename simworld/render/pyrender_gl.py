"""pyrender's GL platform, fixed before pyrender renders anything (imported by
pyrender_backend.py after the platform choice of gl.py).

- OSMesa: PyOpenGL's context registry needs an int context id; pyrender's OSMesa context is a
  ctypes pointer, so `getContext` is wrapped to return its address.
- EGL: pyrender's `delete_context` terminates the device display, which MuJoCo's EGL contexts
  in the same process share: only our context is destroyed.
"""

from __future__ import annotations

import ctypes

from simworld.render import gl

_PLAT = gl.select_platform()
import OpenGL.contextdata  # noqa: E402 (after the platform choice)

if _PLAT.name == "osmesa" and not getattr(OpenGL.contextdata, "_simworld_patched", False):
    _orig_get_context = OpenGL.contextdata.getContext

    def _get_context_int(context=None):
        ctx = _orig_get_context(context)
        if isinstance(ctx, int):
            return ctx
        return ctypes.cast(ctx, ctypes.c_void_p).value

    OpenGL.contextdata.getContext = _get_context_int
    OpenGL.contextdata._simworld_patched = True

import pyrender  # noqa: E402,F401 (imported here first, patched below)


def _delete_context_keep_display(self):
    """pyrender's EGL delete_context calls eglTerminate on the device display, which is shared
    with MuJoCo's EGL contexts in the same process (killing them): destroy only our context."""
    from OpenGL.EGL import eglDestroyContext, eglMakeCurrent, EGL_NO_SURFACE, EGL_NO_CONTEXT
    if self._egl_display is not None and self._egl_context is not None:
        eglMakeCurrent(self._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
        eglDestroyContext(self._egl_display, self._egl_context)
        self._egl_context = None
    self._egl_display = None


if _PLAT.name == "egl":  # (importing pyrender's EGL module under OSMesa would switch PyOpenGL)
    from pyrender.platforms import egl as _pyr_egl
    _pyr_egl.EGLPlatform.delete_context = _delete_context_keep_display
