"""Renderers (MuJoCo, pyrender) against independent ray casting, and their invariants.

Every camera model x backend: depth/height within 1 % (or 2 cm) of ray casting at pixel centres,
the same class and instance, void pixels 0; MuJoCo bit-identical across renders and instances;
the two backends agree; moving a vehicle changes only pixels near it; appearance changes RGB
only; a marker at a known world point lands on the pixel that simworld.geometry predicts.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import simworld.render as R
from simworld.classes import VEHICLE
from simworld.geometry import (
    EquirectCamera, FisheyeCamera, OrthoCamera, PinholeCamera, ground_T_world_cam,
    pinhole_intrinsics, transform_points,
)
from simworld.raycast import RayCaster
from simworld.render import Appearance, AppearanceConfig, make_renderer, sample_appearance

from testscene import MARKER_XYZ, make_test_scene, vehicle_T

PIN = PinholeCamera(320, 240, pinhole_intrinsics(320, 240, 90.0))
PIN_WIDE = PinholeCamera(496, 152, pinhole_intrinsics(496, 152, 81.0))  # kitti-like aspect
EQ = EquirectCamera(512, 256)
FISH = FisheyeCamera.from_fov(256, 256, 190.0)
ORTHO = [OrthoCamera(256, 0.4, (0.0, 0.0)), OrthoCamera(200, 0.25, (-12.0, 8.0))]
POSES = [ground_T_world_cam(0.0, -30.0, 1.6, np.deg2rad(80.0)),
         ground_T_world_cam(-2.0, 8.0, 1.7, np.deg2rad(-30.0)),
         ground_T_world_cam(12.0, 30.0, 3.0, np.deg2rad(150.0))]


def _tilted():
    """A pinhole pose with pitch and roll: checks full rotations, not only yaw."""
    T = ground_T_world_cam(5.0, -25.0, 6.0, np.deg2rad(95.0))
    a, b = np.deg2rad(-20.0), np.deg2rad(7.0)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Rz = np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    T[:3, :3] = T[:3, :3] @ Rx @ Rz  # pitch down in the camera frame (+y is down), then roll
    return T


@pytest.fixture(scope="module")
def scene():
    return make_test_scene()


@pytest.fixture(scope="module")
def caster(scene):
    return RayCaster.from_scene(scene)


@pytest.fixture(scope="module", params=R.BACKENDS)
def renderer(request, scene):
    r = make_renderer(scene, request.param)
    yield r
    r.close()


def _agree(view, ref, depth_frac, cls_frac, rel=0.01, abs_m=0.02):
    d, c, i = ref
    assert view.depth.dtype == np.float32 and view.semantic.dtype == np.uint8
    assert view.instance.dtype == np.uint16
    void = view.semantic == 0
    assert (view.depth[void] == 0).all() and (view.instance[void] == 0).all()
    hit = c > 0
    err = np.abs(view.depth.astype(np.float64) - d)
    ok = (err <= rel * np.maximum(d, 1e-9)) | (err <= abs_m)
    frac_d = ok[hit | ~void].mean()
    frac_c = (view.semantic == c).mean()
    frac_i = (view.instance == i).mean()
    assert frac_d >= depth_frac, f"depth agrees at {frac_d:.4f}"
    assert frac_c >= cls_frac, f"class agrees at {frac_c:.4f}"
    assert frac_i >= cls_frac, f"instance agrees at {frac_i:.4f}"
    # instance ids are consistent with classes wherever both agree with the ray caster
    return frac_d, frac_c


def test_pinhole_matches_raycast(renderer, caster):
    for T in POSES + [_tilted()]:
        v = renderer.render_pinhole(PIN, T, Appearance())
        assert v.rgb.shape == (240, 320, 3) and v.rgb.dtype == np.uint8
        _agree(v, caster.pinhole(PIN, T), 0.99, 0.99)
    v = renderer.render_pinhole(PIN_WIDE, POSES[0], None)
    _agree(v, caster.pinhole(PIN_WIDE, POSES[0]), 0.99, 0.99)


def test_equirect_matches_raycast(renderer, caster):
    for T in POSES:
        v = renderer.render_equirect(EQ, T, Appearance())
        assert v.rgb.shape == (256, 512, 3)
        _agree(v, caster.equirect(EQ, T), 0.985, 0.98)
        ref = caster.equirect(EQ, T)
        same = (v.instance == ref[2]) & (ref[1] > 0)
        err = np.abs(v.depth - ref[0])[same] / ref[0][same]
        assert (err <= 0.01).mean() >= 0.99   # where the label is right, depth is right


def test_fisheye_matches_raycast(renderer, caster):
    """The equidistant fisheye (from cube faces, like the panorama): range and labels agree
    with rays cast through its own pixel centres; outside the image circle is void and black."""
    outside = ~FISH.valid_pixels()
    assert 0.15 < outside.mean() < 0.25      # a 190-degree circle inscribed in the square
    for T in POSES:
        v = renderer.render_ground(FISH, T, Appearance())
        ref = caster.ground(FISH, T)
        _agree(v, ref, 0.985, 0.98)
        same = (v.instance == ref[2]) & (ref[1] > 0)
        err = np.abs(v.depth - ref[0])[same] / ref[0][same]
        assert (err <= 0.01).mean() >= 0.99
        assert (v.depth[outside] == 0).all() and (v.semantic[outside] == 0).all()
        assert (v.rgb[outside] == 0).all() and (v.rgb[v.semantic > 0] > 0).any(-1).mean() > 0.99


def test_ortho_matches_raycast(renderer, caster):
    for cam in ORTHO:
        v = renderer.render_ortho(cam, Appearance())
        assert v.depth.shape == (cam.size, cam.size)
        _agree(v, caster.ortho(cam), 0.99, 0.99, rel=0.0, abs_m=0.02)


def test_void_is_zero(renderer):
    cam = OrthoCamera(64, 1.0, (500.0, 500.0))  # beyond the town
    v = renderer.render_ortho(cam, Appearance())
    assert (v.semantic == 0).all() and (v.depth == 0).all() and (v.instance == 0).all()
    assert (v.rgb == 0).all()                     # default sky colour is 0


def test_rgb_only_ortho_is_the_same_bytes(renderer):
    """render_ortho_rgb (semi-positive tiles: no label pass where the backend allows) gives the
    bytes of render_ortho(...).rgb, sky-coloured void, shadows and sampled colour shifts incl."""
    from dataclasses import replace
    rng = np.random.default_rng(5)
    cfg = AppearanceConfig()
    sky = replace(sample_appearance(cfg, "satellite", rng), sky_rgb=(0.2, 0.5, 0.9))
    cams = [*ORTHO, OrthoCamera(64, 1.0, (40.0, 40.0)), OrthoCamera(48, 2.0, (500.0, 0.0))]
    for k, cam in enumerate(cams):   # the last two lie partly / wholly beyond the scene
        app = replace(sky if k % 2 else sample_appearance(cfg, "satellite", rng),
                      shadows=k % 3 == 0)
        full = renderer.render_ortho(cam, app)
        assert np.array_equal(renderer.render_ortho_rgb(cam, app), full.rgb), (renderer.backend, k)
        if k == len(cams) - 1:
            assert (full.instance == 0).all()


def test_semi_positive_tiles_are_crops_of_one_render(renderer):
    """render_ortho_rgb_tiles: VIGOR's semi-positive layout (three tiles half a tile apart)
    comes from one render of their bounding tile; each crop shows the scene on the pixels of a
    render of its own (the sky-coloured void: the same pixels), shading within a few levels
    (pyrender: <= 1; MuJoCo's lighting depends on the camera position, above each tile centre);
    cameras off one pixel lattice fall back to separate renders, byte for byte."""
    from dataclasses import replace
    app = replace(sample_appearance(AppearanceConfig(), "satellite", np.random.default_rng(2)),
                  sky_rgb=(0.2, 0.5, 0.9))
    S, mpp, h = 96, 0.5, 48 * 0.5                       # the last tile reaches beyond the scene
    cams = [OrthoCamera(S, mpp, c) for c in ((40.0, 20.0), (40.0 + h, 20.0), (40.0 + h, 20.0 - h))]
    sky = np.round(np.array(app.sky_rgb) * 255).astype(np.uint8)
    for crop, cam in zip(renderer.render_ortho_rgb_tiles(cams, app), cams):
        own = renderer.render_ortho_rgb(cam, app)
        assert crop.shape == own.shape == (S, S, 3) and crop.flags["C_CONTIGUOUS"]
        void_crop, void_own = (crop == sky).all(-1), (own == sky).all(-1)
        assert void_own.any() and (void_crop == void_own).mean() > 0.998, renderer.backend
        diff = np.abs(crop.astype(int) - own.astype(int))   # MuJoCo: camera-dependent light
        assert diff.mean() < 3.0 and (diff.max(-1) <= 10).mean() > 0.98, renderer.backend
    off = [cams[0], OrthoCamera(S, mpp, (40.0 + h + 0.1, 20.0))]   # 0.2 px off the lattice
    for tile, cam in zip(renderer.render_ortho_rgb_tiles(off, app), off):
        assert np.array_equal(tile, renderer.render_ortho_rgb(cam, app))


def test_labels_only_render(renderer, caster):
    v = renderer.render_pinhole(PIN, POSES[0], None)
    assert v.rgb is None
    _agree(v, caster.pinhole(PIN, POSES[0]), 0.99, 0.99)


def test_projection_of_marker(renderer, scene):
    marker = next(o for o in scene.objects if o.name == "marker")
    p = np.array(MARKER_XYZ)
    for T in POSES[:1] + [_tilted()]:
        pc = transform_points(np.linalg.inv(T), p[None])[0]
        uv, z = PIN.project(pc)
        v = renderer.render_pinhole(PIN, T, None)
        assert z > 0 and v.instance[int(uv[1]), int(uv[0])] == marker.instance_id
        ys, xs = np.nonzero(v.instance == marker.instance_id)
        # the cube's pixel centroid sits on the projected centre (within a pixel)
        assert abs(xs.mean() + 0.5 - uv[0]) < 1.0 and abs(ys.mean() + 0.5 - uv[1]) < 1.0
        ve = renderer.render_equirect(EQ, T, None)
        uv, _ = EQ.project(pc)
        assert ve.instance[int(uv[1]), int(uv[0])] == marker.instance_id
    cam = OrthoCamera(128, 0.1, (MARKER_XYZ[0] + 2.0, MARKER_XYZ[1] - 3.0))
    vo = renderer.render_ortho(cam, None)
    uv = cam.project(p[:2])
    assert vo.instance[int(uv[1]), int(uv[0])] == marker.instance_id
    assert abs(vo.depth[int(uv[1]), int(uv[0])] - (MARKER_XYZ[2] + 0.25)) < 0.01


def test_moving_a_vehicle_changes_only_nearby_pixels(renderer, scene):
    car = next(o for o in scene.transient_objects if o.name == "car0")
    T = POSES[1]
    before = renderer.render_pinhole(PIN, T, Appearance())
    try:
        renderer.move_objects({car.instance_id: vehicle_T(-2.0, 6.0, 0.0)})
        after = renderer.render_pinhole(PIN, T, Appearance())
    finally:
        renderer.reset_transients()
    changed = (before.instance != after.instance) | (np.abs(before.depth - after.depth) > 1e-6)
    assert changed.sum() > 100
    near = (before.instance == car.instance_id) | (after.instance == car.instance_id)
    # dilate by 2 px: shading/shadow-free renders change nowhere else
    import cv2
    near = cv2.dilate(near.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert not (changed & ~near).any()
    again = renderer.render_pinhole(PIN, T, Appearance())
    assert np.array_equal(again.instance, before.instance)


def test_set_transients_hides_and_adds(renderer, scene):
    T = POSES[1]
    try:
        renderer.set_transients([])
        v = renderer.render_pinhole(PIN, T, None)
        assert not (v.semantic == VEHICLE).any()
        static = RayCaster(*scene.with_transients([]).world_triangles())
        _agree(v, static.pinhole(PIN, T), 0.99, 0.99)
        # a brand-new vehicle id: added on the fly
        car = scene.transient_objects[0]
        from dataclasses import replace
        new = replace(car, name="car_new", instance_id=900, T_world_obj=vehicle_T(2.0, 4.0, 0.5))
        renderer.set_transients([new])
        v = renderer.render_pinhole(PIN, T, None)
        assert (v.instance == 900).sum() > 50
        ref = RayCaster(*scene.with_transients([new]).world_triangles())
        _agree(v, ref.pinhole(PIN, T), 0.99, 0.99)
    finally:
        renderer.reset_transients()


def test_appearance_changes_rgb_only(renderer):
    rng = np.random.default_rng(3)
    cfg = AppearanceConfig()
    a, b = sample_appearance(cfg, "ground", rng), sample_appearance(cfg, "satellite", rng)
    assert a != b
    T = POSES[0]
    va, vb = renderer.render_pinhole(PIN, T, a), renderer.render_pinhole(PIN, T, b)
    assert np.array_equal(va.depth, vb.depth) and np.array_equal(va.semantic, vb.semantic)
    assert np.array_equal(va.instance, vb.instance)
    assert np.abs(va.rgb.astype(int) - vb.rgb.astype(int)).mean() > 5
    # textures off only changes the textured building
    from dataclasses import replace
    Tt = ground_T_world_cam(0.0, -24.0, 1.6, np.pi)   # facing the textured building
    t_on = renderer.render_pinhole(PIN, Tt, replace(a, textures=True))
    t_off = renderer.render_pinhole(PIN, Tt, replace(a, textures=False))
    diff = np.any(t_on.rgb != t_off.rgb, axis=-1)
    tex_id = next(o.instance_id for o in renderer.scene.objects if o.texture)
    assert diff.any() and diff[t_on.instance != tex_id].mean() < 0.01
    # season tints trees
    s1 = renderer.render_pinhole(PIN, T, replace(a, season="summer"))
    s2 = renderer.render_pinhole(PIN, T, replace(a, season="autumn"))
    tree = s1.semantic == 4
    d = np.any(s1.rgb != s2.rgb, axis=-1)
    assert d[tree].mean() > 0.9 and d[~tree].mean() < 0.01
    # shadows darken some ground without touching labels
    sh = renderer.render_ortho(ORTHO[0], replace(a, shadows=True))
    ns = renderer.render_ortho(ORTHO[0], replace(a, shadows=False))
    assert np.array_equal(sh.semantic, ns.semantic)
    assert (sh.rgb.astype(int).sum(-1) < ns.rgb.astype(int).sum(-1) - 20).mean() > 0.005


def test_sample_appearance_deterministic():
    cfg = AppearanceConfig()
    a = sample_appearance(cfg, "satellite", np.random.default_rng(7))
    b = sample_appearance(cfg, "satellite", np.random.default_rng(7))
    assert a == b
    with pytest.raises(ValueError):
        sample_appearance(cfg, "aerial", np.random.default_rng(0))
    from simworld.config import ConfigError, validate
    with pytest.raises(ConfigError):
        validate(AppearanceConfig, {"ground": {"sun_elevation_deg": [50, 10]}}, "x.yaml")


def test_unsupported_K_raises(renderer):
    K = pinhole_intrinsics(320, 240, 90.0)
    K[0, 2] += 5.0
    with pytest.raises(ValueError, match="principal point"):
        renderer.render_pinhole(PinholeCamera(320, 240, K), POSES[0], None)


def test_mujoco_bit_identical(scene):
    app = sample_appearance(AppearanceConfig(), "ground", np.random.default_rng(1))
    with make_renderer(scene, "mujoco") as r1, make_renderer(scene, "mujoco") as r2:
        for f in (lambda r: r.render_equirect(EQ, POSES[0], app),
                  lambda r: r.render_ortho(ORTHO[0], app)):
            a, b, c = f(r1), f(r1), f(r2)
            for x, y in ((a, b), (a, c)):
                assert np.array_equal(x.rgb, y.rgb) and np.array_equal(x.depth, y.depth)
                assert np.array_equal(x.semantic, y.semantic)
                assert np.array_equal(x.instance, y.instance)


def test_backends_agree(scene):
    with make_renderer(scene, "mujoco") as m, make_renderer(scene, "pyrender") as p:
        for f in (lambda r: r.render_pinhole(PIN, POSES[1], None),
                  lambda r: r.render_equirect(EQ, POSES[0], None),
                  lambda r: r.render_ortho(ORTHO[0], None)):
            a, b = f(m), f(p)
            assert (a.semantic == b.semantic).mean() > 0.995
            both = (a.semantic > 0) & (b.semantic > 0)
            rel = np.abs(a.depth - b.depth)[both] / np.maximum(np.abs(a.depth[both]), 1.0)
            assert (rel < 1e-3).mean() > 0.99


_OSMESA = """
import sys, numpy as np
import importlib.util, simworld
# load simworld.render.gl alone and pretend EGL is missing: the package must fall back to OSMesa
spec = importlib.util.spec_from_file_location("simworld.render.gl", sys.argv[3])
g = importlib.util.module_from_spec(spec); sys.modules["simworld.render.gl"] = g
spec.loader.exec_module(g)
g._egl_devices = lambda: None
import simworld.render
p = simworld.render.PLATFORM
assert p.name == 'osmesa', p
from simworld.render import make_renderer
from testscene import make_test_scene
from simworld.geometry import OrthoCamera, EquirectCamera, ground_T_world_cam
with make_renderer(make_test_scene(), sys.argv[1]) as r:
    out = []
    for _ in range(2):  # two sizes in turn: OSMesa must not lose state on a size change
        a = r.render_ortho(OrthoCamera(64, 2.0, (0.0, 0.0)), None)
        b = r.render_equirect(EquirectCamera(128, 64), ground_T_world_cam(0, -30, 1.6, 1.4), None)
    out = [a.depth, a.semantic, b.depth.ravel(), b.semantic.ravel()]
np.savez(sys.argv[2], *out)
"""


def _osmesa_available():
    from simworld.render.gl import _osmesa_works
    return _osmesa_works()


@pytest.mark.skipif(not _osmesa_available(), reason="libOSMesa not installed")
@pytest.mark.parametrize("backend", R.BACKENDS)
def test_osmesa_fallback(backend, scene, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__)]   # tests/testscene.py
                                        + [p for p in [env.get("PYTHONPATH")] if p])
    out = tmp_path / "d.npz"
    gl_py = os.path.join(os.path.dirname(R.__file__), "gl.py")
    subprocess.run([sys.executable, "-c", _OSMESA, backend, str(out), gl_py], env=env, check=True,
                   timeout=120)
    with make_renderer(scene, backend) as r:
        a = r.render_ortho(OrthoCamera(64, 2.0, (0.0, 0.0)), None)
        b = r.render_equirect(EquirectCamera(128, 64), ground_T_world_cam(0, -30, 1.6, 1.4), None)
    d = np.load(out)
    assert np.abs(d["arr_0"] - a.depth).max() < 1e-3 and (d["arr_1"] == a.semantic).all()
    assert (d["arr_3"] == b.semantic.ravel()).mean() > 0.999
    same = d["arr_3"] == b.semantic.ravel()
    assert np.abs(d["arr_2"] - b.depth.ravel())[same].max() < 1e-2


def test_platform_chosen():
    assert R.PLATFORM.name in ("egl", "osmesa")
    assert os.environ["MUJOCO_GL"] == os.environ["PYOPENGL_PLATFORM"] == R.PLATFORM.name


def test_no_platform_is_one_clear_sentence():
    code = """
import sys, importlib.util
spec = importlib.util.spec_from_file_location("simworld_gl_probe", sys.argv[1])
g = importlib.util.module_from_spec(spec); sys.modules["simworld_gl_probe"] = g
spec.loader.exec_module(g)
g._egl_devices = lambda: None
g._osmesa_works = lambda: False
try:
    g.select_platform()
except RuntimeError as e:
    print(e)
"""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    gl_py = os.path.join(os.path.dirname(R.__file__), "gl.py")
    out = subprocess.run([sys.executable, "-c", code, gl_py], env=env, capture_output=True,
                         text=True, timeout=60).stdout.strip()
    assert out.startswith("No off-screen OpenGL platform works here") and out.count(".") <= 2


def test_mujoco_label_lookup_decodes_every_id_colour():
    """MujocoRenderer._labels against its definition: each pixel's id colour (red + green << 8
    [+ blue << 16]) indexes the per-drawn-geom label tables, ids beyond them clamped to the
    last entry, rows flipped from GL's bottom-first order; the same on the one-byte fast path
    (fewer than 255 geoms drawn) and the general one."""
    from simworld.render.mujoco_backend import MujocoRenderer
    rng = np.random.default_rng(11)
    for n, wide in ((3, False), (253, False), (254, False), (300, False), (70000, True)):
        # a few ids beyond the tables (a colour needs a green byte only past 255 geoms)
        ids = rng.integers(0, n + 6 if n + 2 > 256 else min(n + 6, 256), (13, 17))
        seg = np.stack([ids & 255, (ids >> 8) & 255, (ids >> 16) & 255], -1).astype(np.uint8)
        lut_i = rng.integers(0, 60000, n + 2).astype(np.uint16)
        lut_c = rng.integers(0, 9, n + 2).astype(np.uint8)
        inst, cls = MujocoRenderer._labels(seg, lut_i, lut_c, wide)
        k = np.minimum(ids[::-1], n + 1)
        if not wide:   # the general path reads red and green only below 65535 geoms
            k = np.minimum(ids[::-1] & 0xFFFF, n + 1)
        assert inst.dtype == np.uint16 and cls.dtype == np.uint8
        assert np.array_equal(inst, lut_i[k]) and np.array_equal(cls, lut_c[k]), n


def test_one_raster_thread_defaults_llvmpipe_to_one_thread(monkeypatch):
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    R.gl.one_raster_thread()
    assert os.environ["LP_NUM_THREADS"] == "1"
    monkeypatch.setenv("LP_NUM_THREADS", "3")   # the user's choice stands
    R.gl.one_raster_thread()
    assert os.environ["LP_NUM_THREADS"] == "3"


def test_color_shift_is_a_per_channel_table_and_sky_fills_the_void():
    """apply_color_shift against its definition pixel by pixel: channel c of every pixel goes
    to clip(floor(v * gain_c + 255 offset_c + 0.5)), void pixels get round(255 sky_rgb),
    whatever the mask's memory layout."""
    from simworld.render.appearance import apply_color_shift
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    void = rng.random((37, 53)) < 0.4
    app = Appearance(0.0, 0.5, 1.0, 0.3, (1.3, 0.8, 1.0), (0.05, -0.1, 0.0), "summer", True,
                     False, (0.6, 0.7, 0.9))
    table = np.empty_like(rgb)
    for c, (g, o) in enumerate(zip(app.rgb_gain, app.rgb_offset)):
        table[..., c] = np.clip(np.floor(rgb[..., c] * g + 255.0 * o + 0.5), 0, 255)
    want = table.copy()
    want[void] = (153, 178, 230)   # round(255 * (0.6, 0.7, 0.9))
    for mask in (void, np.asfortranarray(void), np.repeat(void, 2, axis=1)[:, ::2]):
        out = apply_color_shift(rgb, app, mask)
        assert out.dtype == np.uint8 and np.array_equal(out, want)
    assert np.array_equal(apply_color_shift(rgb, app, np.zeros_like(void)), table)
    before = rgb.copy()
    apply_color_shift(rgb, app, void)
    assert np.array_equal(rgb, before)   # the input is left as it was
