"""The panorama's cube-face assembly (simworld/render/cubemap.py) on hand-made faces."""

import numpy as np

from simworld.geometry import EquirectCamera
from simworld.render.base import RawView
from simworld.render.cubemap import FACE_ROTATIONS, CubeRemap


def _faces(zdepth_of_face) -> list[RawView]:
    out = []
    for k in range(6):
        z, inst = zdepth_of_face(k)
        out.append(RawView(None, z.astype(np.float64), inst.astype(np.uint16),
                           (inst > 0).astype(np.uint8)))
    return out


def test_fronto_parallel_faces_give_exact_range():
    """Every face a plane at z = 10 m: range = 10 / (ray . axis) on every pixel."""
    cube = CubeRemap(EquirectCamera(64, 32))
    G = cube.gsize
    faces = _faces(lambda k: (np.full((G, G), 10.0), np.ones((G, G))))
    _, rng, inst, _ = cube.assemble(faces)
    assert (inst == 1).all()
    np.testing.assert_allclose(rng, 10.0 / cube.cos, rtol=1e-5)


def test_one_instance_at_two_depths_never_steps_through_infinity():
    """Through a gap one instance can be far in one face row and near in the next (a road
    seen past a building); the far row's pixels whose own-side neighbour is another instance
    used to extrapolate away from the near row across 1/z = 0: ranges of km, or 0 on a
    labelled pixel (vigor-like val_000293: 626 km). Now every labelled pixel keeps a range
    within a factor 2 of a face pixel it samples."""
    cube = CubeRemap(EquirectCamera(64, 32))
    G = cube.gsize
    r0 = G // 2

    def face(k):
        z = np.full((G, G), 10.0)          # instance 1, near
        inst = np.ones((G, G))
        z[r0 - 1] = 300.0                   # instance 1 again, far (the gap's row)
        z[: r0 - 1] = 20.0                  # instance 2 (a building) above it
        inst[: r0 - 1] = 2
        return z, inst

    _, rng, inst, _ = cube.assemble(_faces(face))
    z_cam = rng * cube.cos                  # back to z-depth of the sampled face
    lab = inst != 0
    assert lab.all() and np.isfinite(rng).all()
    assert (rng[lab] > 0).all()
    assert z_cam.max() <= 2.0 * 300.0 * (1 + 1e-5)
    assert z_cam.min() >= 0.5 * 10.0 * (1 - 1e-5)
    far = np.isclose(z_cam, 300.0, rtol=0.5)
    assert far.any()                        # the gap row is still seen, at its own depth


def test_tilted_ground_plane_stays_exact_under_the_guard():
    """A ground plane 2 m below the camera on every face (void above the horizon): the stepped
    1/z is exact on a plane, and the guard leaves it so but for the rows at the horizon."""
    cam = EquirectCamera(128, 64)
    cube = CubeRemap(cam)
    G, F, h = cube.gsize, cube.face, 2.0
    c = np.arange(G) + 0.5 - G / 2.0
    uu, vv = np.meshgrid(c / (F / 2.0), c / (F / 2.0))                  # face rays (x, y, 1)
    rays_f = np.stack([uu, vv, np.ones_like(uu)], -1)

    def face(k):
        y_cam = rays_f @ FACE_ROTATIONS[k][1]                             # camera y (down) of the ray
        hit = y_cam > 1e-9
        z = np.where(hit, h / np.where(hit, y_cam, 1.0), 0.0)            # z-depth along the face axis
        return z, hit.astype(np.int64)

    _, rng, inst, _ = cube.assemble(_faces(face))
    ray_y = cam.rays()[..., 1]
    ok = (inst != 0) & (ray_y > 0.05)                                    # 3 deg below the horizon on
    want = h / ray_y[ok]
    np.testing.assert_allclose(rng[ok], want, rtol=1e-4)
