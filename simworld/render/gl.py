"""Choose the off-screen OpenGL platform before anything imports mujoco, pyrender or OpenGL.

MuJoCo reads `MUJOCO_GL` and PyOpenGL reads `PYOPENGL_PLATFORM` once, at their first import, and
the two must agree (both `egl` or both `osmesa`, see notes/rendering.md). `simworld.render`
calls `select_platform()` when it is imported, so import `simworld.render` (or call
`select_platform()`) before `import pyrender` / `import OpenGL` anywhere in a process.
`import mujoco` before it is tolerated (the MuJoCo backend takes its context class from
`mujoco.egl` / `mujoco.osmesa` itself rather than from MUJOCO_GL read at mujoco's import), but
importing simworld.render first is the documented order. Order of preference:

1. the environment, if the user set `MUJOCO_GL` and/or `PYOPENGL_PLATFORM` (checked for agreement);
2. EGL, probed with ctypes (no PyOpenGL import): a GPU device is preferred over Mesa's software
   device and selected through `MUJOCO_EGL_DEVICE_ID` / `EGL_DEVICE_ID`;
3. OSMesa (`libOSMesa`), probed by creating a tiny context;
4. otherwise a RuntimeError with one sentence.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from dataclasses import dataclass

_PLATFORMS = ("egl", "osmesa")
_CHOSEN: "GLPlatform | None" = None


@dataclass(frozen=True)
class GLPlatform:
    name: str            # 'egl' or 'osmesa'
    device: str          # 'gpu', 'software' or 'unknown' (EGL device kind); 'cpu' for osmesa
    device_index: int    # EGL device index handed to mujoco/pyrender (-1 if not applicable)
    source: str          # 'environment' or 'probe'


def one_raster_thread() -> None:
    """Let Mesa's llvmpipe rasterize in one thread in this process (`LP_NUM_THREADS=1`, unless
    the user set it), for processes that are each one of many renderers on the cores (the
    generation pool's workers, Ray actors, benchmarks/render.py's workers): the processes use
    the cores, and a worker's extra raster threads would only contend with the other workers.
    The pixels do not depend on it. Call it before the process creates a GL context."""
    os.environ.setdefault("LP_NUM_THREADS", "1")


# ----------------------------------------------------------------------------------- probes

def _egl_devices() -> list[str] | None:
    """Kinds ('gpu'/'software') of EGL devices whose display initialises; None if EGL is absent."""
    path = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(path)
    except OSError:
        return None
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]

    def proc(name, restype, *argtypes):
        addr = egl.eglGetProcAddress(name.encode())
        return ctypes.CFUNCTYPE(restype, *argtypes)(addr) if addr else None

    query = proc("eglQueryDevicesEXT", ctypes.c_uint, ctypes.c_int,
                 ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int))
    get_display = proc("eglGetPlatformDisplayEXT", ctypes.c_void_p, ctypes.c_uint,
                       ctypes.c_void_p, ctypes.c_void_p)
    dev_string = proc("eglQueryDeviceStringEXT", ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)
    if query is None or get_display is None:
        return None
    n = ctypes.c_int(0)
    if not query(0, None, ctypes.byref(n)) or n.value < 1:
        return None
    devs = (ctypes.c_void_p * n.value)()
    if not query(n.value, devs, ctypes.byref(n)):
        return None
    egl.eglInitialize.restype = ctypes.c_uint
    egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    egl.eglTerminate.argtypes = [ctypes.c_void_p]
    kinds = []
    for i in range(n.value):
        disp = get_display(0x313F, devs[i], None)  # EGL_PLATFORM_DEVICE_EXT
        ok = bool(disp) and bool(egl.eglInitialize(disp, None, None))
        if not ok:
            kinds.append("broken")
            continue
        ext = (dev_string(devs[i], 0x3055) or b"") if dev_string else b""  # EGL_EXTENSIONS
        kinds.append("software" if b"EGL_MESA_device_software" in ext else "gpu")
        egl.eglTerminate(disp)
    return kinds


def _osmesa_works() -> bool:
    path = ctypes.util.find_library("OSMesa")
    for cand in ([path] if path else []) + ["libOSMesa.so.8", "libOSMesa.so"]:
        try:
            lib = ctypes.CDLL(cand)
            break
        except OSError:
            continue
    else:
        return False
    lib.OSMesaCreateContextExt.restype = ctypes.c_void_p
    lib.OSMesaCreateContextExt.argtypes = [ctypes.c_uint, ctypes.c_int, ctypes.c_int,
                                           ctypes.c_int, ctypes.c_void_p]
    lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
    ctx = lib.OSMesaCreateContextExt(0x1908, 24, 0, 0, None)  # OSMESA_RGBA
    if not ctx:
        return False
    lib.OSMesaDestroyContext(ctx)
    return True


# ----------------------------------------------------------------------------------- selection

def _set_env(name: str, device_index: int) -> None:
    os.environ["MUJOCO_GL"] = name
    os.environ["PYOPENGL_PLATFORM"] = name
    if name == "egl" and device_index >= 0:
        os.environ.setdefault("MUJOCO_EGL_DEVICE_ID", str(device_index))
        os.environ.setdefault("EGL_DEVICE_ID", str(device_index))


def select_platform(prefer: str | None = None) -> GLPlatform:
    """Pick and export the GL platform once per process; later calls return the same choice.

    prefer: 'egl' or 'osmesa' to force one (also via env SIMWORLD_GL). Raises RuntimeError if no
    platform works or if mujoco/OpenGL were imported before with a different/unset platform.
    """
    global _CHOSEN
    if _CHOSEN is not None:
        return _CHOSEN
    prefer = prefer or os.environ.get("SIMWORLD_GL") or None
    env_mj, env_gl = os.environ.get("MUJOCO_GL"), os.environ.get("PYOPENGL_PLATFORM")
    if env_mj or env_gl:
        if env_mj and env_gl and env_mj != env_gl:
            raise RuntimeError(f"MUJOCO_GL={env_mj!r} and PYOPENGL_PLATFORM={env_gl!r} disagree; "
                               "set both to 'egl' or both to 'osmesa'.")
        name = env_mj or env_gl
        if name not in _PLATFORMS:
            raise RuntimeError(f"GL platform {name!r} from the environment is not supported; "
                               "use 'egl' or 'osmesa'.")
        dev = int(os.environ.get("MUJOCO_EGL_DEVICE_ID", os.environ.get("EGL_DEVICE_ID", -1)))
        _set_env(name, dev)
        _CHOSEN = GLPlatform(name, "unknown" if name == "egl" else "cpu", dev, "environment")
        return _CHOSEN
    # mujoco imported earlier (e.g. by the town's physics) is fine: the MuJoCo backend takes
    # its GL context class from mujoco.egl / mujoco.osmesa directly. PyOpenGL is not: it fixes
    # its platform at first import.
    early = [m for m in ("OpenGL", "pyrender") if m in sys.modules]
    if early:
        raise RuntimeError(f"{', '.join(early)} was imported before simworld.render chose a GL "
                           "platform; import simworld.render first or set MUJOCO_GL and "
                           "PYOPENGL_PLATFORM yourself.")
    order = [prefer] if prefer else list(_PLATFORMS)
    for name in order:
        if name == "egl":
            kinds = _egl_devices()
            if kinds:
                for want in ("gpu", "software"):
                    if want in kinds:
                        idx = kinds.index(want)
                        _set_env("egl", idx)
                        _CHOSEN = GLPlatform("egl", want, idx, "probe")
                        return _CHOSEN
        elif name == "osmesa":
            if _osmesa_works():
                _set_env("osmesa", -1)
                _CHOSEN = GLPlatform("osmesa", "cpu", -1, "probe")
                return _CHOSEN
        else:
            raise RuntimeError(f"unknown GL platform {name!r}; use 'egl' or 'osmesa'.")
    raise RuntimeError("No off-screen OpenGL platform works here: install EGL "
                       "(libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa (libosmesa6).")


def chosen_platform() -> GLPlatform | None:
    """The platform chosen in this process, or None before `select_platform`."""
    return _CHOSEN
