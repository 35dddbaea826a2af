"""simworld.raycast against hand-computed hits (independent of any renderer)."""

import numpy as np

from simworld.geometry import (
    EquirectCamera, OrthoCamera, PinholeCamera, ground_T_world_cam, pinhole_intrinsics,
)
from simworld.raycast import RayCaster
from simworld.scene import Scene, SceneObject

from testscene import box_mesh, quad_mesh


def _scene():
    v, f, _ = quad_mesh([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)])
    bv, bf, _ = box_mesh((10, -5, 0), (20, 5, 8))
    return Scene([SceneObject("ground", 5, 1, v, f), SceneObject("box", 3, 7, bv, bf)])


def test_pinhole_hits_wall_and_ground():
    rc = RayCaster.from_scene(_scene())
    cam = PinholeCamera(64, 48, pinhole_intrinsics(64, 48, 60.0))
    T = ground_T_world_cam(0.0, 0.0, 2.0, 0.0)  # looking east at the box face x = 10
    z, cls, inst = rc.pinhole(cam, T)
    # centre-ish pixel rows above the horizon hit the wall at z-depth exactly 10
    assert np.allclose(z[10:24, 20:44], 10.0)
    assert (cls[10:24, 20:44] == 3).all() and (inst[10:24, 20:44] == 7).all()
    # bottom row: ground, z-depth = h / (ray y-slope)
    uv = np.array([[32.0, 47.5]])
    zz, c, _ = rc.pinhole(cam, T, uv)
    fy = cam.K[1, 1]
    assert c[0] == 5 and np.isclose(zz[0], 2.0 * fy / (47.5 - 24.0))


def test_equirect_range_and_sky():
    rc = RayCaster.from_scene(_scene())
    cam = EquirectCamera(64, 32)
    T = ground_T_world_cam(0.0, 0.0, 2.0, 0.0)
    rng, cls, _ = rc.equirect(cam, T)
    assert (cls[:8] == 0).all() and (rng[:8] == 0).all()          # sky above: void, 0
    uv = np.array([[32.0, 16.0]])                                  # straight ahead on the horizon
    r, c, _ = rc.equirect(cam, T, uv)
    assert c[0] == 3 and np.isclose(r[0], 10.0)


def test_ortho_heights():
    rc = RayCaster.from_scene(_scene())
    cam = OrthoCamera(40, 1.0, (15.0, 0.0))
    h, cls, inst = rc.ortho(cam)
    assert np.allclose(h[cls == 3], 8.0) and np.allclose(h[cls == 5], 0.0)
    # pixel centre of world (15, 0) is the box top
    u, v = cam.project(np.array([15.0, 0.0]))
    assert cls[int(v), int(u)] == 3
    # outside the ground plane: void with height 0
    far = OrthoCamera(8, 1.0, (200.0, 0.0))
    h2, c2, _ = rc.ortho(far)
    assert (c2 == 0).all() and (h2 == 0).all()
