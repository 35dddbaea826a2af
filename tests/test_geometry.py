"""Camera models and poses of SPEC section 1: round trips and hand-checked values."""

import numpy as np
import pytest
import torch

from simworld.geometry import (
    GROUND_CAMERAS, EquirectCamera, FisheyeCamera, OrthoCamera, PinholeCamera, angle_error_deg,
    equirect_project, ground_cam_to_world, ground_camera_from_fov, ground_camera_from_meta,
    ground_T_world_cam, in_central_quarter, lateral_longitudinal, pinhole_intrinsics, pixel_to_grid,
    stack_cameras, world_to_ground_cam, wrap_deg, yaw_to_R_world_cam,
)


def test_yaw_axes_match_spec():
    for psi in np.deg2rad([0.0, 30.0, 90.0, -135.0]):
        R = yaw_to_R_world_cam(np.float64(psi))
        np.testing.assert_allclose(R[:, 2], [np.cos(psi), np.sin(psi), 0], atol=1e-12)  # forward
        np.testing.assert_allclose(R[:, 0], [np.sin(psi), -np.cos(psi), 0], atol=1e-12)  # right
        np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # down
        np.testing.assert_allclose(np.linalg.det(R), 1.0)


def test_cam_world_round_trip_and_matches_T():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(2, 1, 5, 3))
    x, y, z, yaw = (rng.normal(size=(2, 3)) for _ in range(4))
    w = ground_cam_to_world(pts, x, y, z, yaw)
    assert w.shape == (2, 3, 5, 3)
    back = world_to_ground_cam(w, x, y, z, yaw)
    np.testing.assert_allclose(back, np.broadcast_to(pts, back.shape), atol=1e-12)
    T = ground_T_world_cam(x[1, 2], y[1, 2], z[1, 2], yaw[1, 2])
    np.testing.assert_allclose(w[1, 2], pts[1, 0] @ T[:3, :3].T + T[:3, 3], atol=1e-12)


def test_pinhole_principal_point_and_round_trip():
    K = pinhole_intrinsics(1242, 376, 81.0)
    assert K[0, 2] == 621.0 and K[1, 2] == 188.0
    cam = PinholeCamera(1242, 376, K)
    # The optical axis hits the boundary between the two middle columns.
    uv, z = cam.project(np.array([0.0, 0.0, 5.0]))
    np.testing.assert_allclose(uv, [621.0, 188.0])
    # The left image edge is at half the horizontal FoV.
    uv, _ = cam.project(np.array([-np.tan(np.deg2rad(40.5)), 0.0, 1.0]))
    np.testing.assert_allclose(uv[0], 0.0, atol=1e-9)
    rng = np.random.default_rng(1)
    uvs = rng.uniform([0, 0], [1242, 376], size=(100, 2))
    d = rng.uniform(1, 80, size=100)
    uv2, z2 = cam.project(cam.unproject(uvs, d))
    np.testing.assert_allclose(uv2, uvs, atol=1e-9)
    np.testing.assert_allclose(z2, d)


def test_pinhole_rays_have_unit_z():
    cam = PinholeCamera(64, 32, pinhole_intrinsics(64, 32, 80.0))
    rays = cam.rays()
    assert rays.shape == (32, 64, 3)
    np.testing.assert_allclose(rays[..., 2], 1.0)
    uv, _ = cam.project(rays[5, 7])
    np.testing.assert_allclose(uv, [7.5, 5.5])


def test_pinhole_resize_keeps_rays():
    cam = PinholeCamera(1240, 376, pinhole_intrinsics(1240, 376, 81.0))
    small = cam.resized(620, 188)
    X = np.array([1.0, -0.4, 7.0])
    uv_big, _ = cam.project(X)
    uv_small, _ = small.project(X)
    np.testing.assert_allclose(uv_small, uv_big / 2.0)


def test_equirect_spec_directions():
    W, H = 512, 256
    cam = EquirectCamera(W, H)
    # centre column boundary looks forward; u increasing turns right (camera +x).
    uv, r = cam.project(np.array([[0.0, 0.0, 3.0], [2.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [0, -1.0, 0]]))
    np.testing.assert_allclose(uv[0], [W / 2, H / 2], atol=1e-9)
    np.testing.assert_allclose(uv[1], [3 * W / 4, H / 2], atol=1e-9)
    np.testing.assert_allclose(uv[2], [W / 4, H / 2], atol=1e-9)
    np.testing.assert_allclose(uv[3, 1], 0.0, atol=1e-9)  # straight up (camera -y) is v = 0
    np.testing.assert_allclose(r, [3.0, 2.0, 2.0, 1.0])


def test_equirect_round_trip_and_wrap():
    cam = EquirectCamera(512, 256)
    rng = np.random.default_rng(2)
    uvs = rng.uniform([0, 0.5], [512, 255.5], size=(200, 2))
    rr = rng.uniform(0.5, 90, size=200)
    uv2, r2 = cam.project(cam.unproject(uvs, rr))
    du = (uv2[:, 0] - uvs[:, 0] + 256) % 512 - 256  # u wraps at W
    np.testing.assert_allclose(du, 0, atol=1e-8)
    np.testing.assert_allclose(uv2[:, 1], uvs[:, 1], atol=1e-8)
    np.testing.assert_allclose(r2, rr)
    # directly behind maps to the seam u = 0 == W
    uv, _ = equirect_project(np.array([1e-12, 0.0, -1.0]), 512, 256)
    assert min(uv[0], 512 - uv[0]) < 1e-6


def test_ortho_spec_mapping_and_round_trip():
    cam = OrthoCamera(640, 0.1, (100.0, 200.0))
    uv = cam.project(np.array([[100.0, 200.0], [101.0, 200.0], [100.0, 201.0]]))
    np.testing.assert_allclose(uv, [[320, 320], [330, 320], [320, 310]])  # east = +u, north = -v
    rng = np.random.default_rng(3)
    xy = rng.uniform(60, 240, size=(50, 2))
    np.testing.assert_allclose(cam.unproject(cam.project(xy)), xy, atol=1e-9)
    assert in_central_quarter(np.array([320.0, 320.0]), 640)
    assert not in_central_quarter(np.array([160.0, 320.0]), 640)
    # pixel (0, 0) centre is half a pixel in from the north-west corner
    np.testing.assert_allclose(cam.pixel_xy()[0, 0], [100 - 32 + 0.05, 200 + 32 - 0.05])
    half = cam.resized(320)
    np.testing.assert_allclose(half.project(xy), cam.project(xy) / 2.0, atol=1e-9)


def test_torch_matches_numpy_with_gradients():
    cam = EquirectCamera(64, 32)
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(10, 3)) * 5
    uv_np, r_np = cam.project(pts)
    t = torch.tensor(pts, dtype=torch.float64, requires_grad=True)
    uv_t, r_t = cam.project(t)
    np.testing.assert_allclose(uv_t.detach().numpy(), uv_np, atol=1e-9)
    r_t.sum().backward()
    assert t.grad is not None and torch.isfinite(t.grad).all()
    K = torch.tensor(pinhole_intrinsics(64, 32, 80.0))
    pc = PinholeCamera(64, 32, K.numpy())
    uvp, _ = pc.project(torch.tensor(pts[pts[:, 2] > 0]))
    np.testing.assert_allclose(uvp.numpy(), pc.project(pts[pts[:, 2] > 0])[0])


def test_grid_sample_convention_reads_pixel_centres():
    img = torch.arange(12, dtype=torch.float32).reshape(1, 1, 3, 4)
    uv = torch.tensor([[[[2.5, 1.5], [0.5, 0.5]]]])  # centres of pixel (2,1) and (0,0)
    g = pixel_to_grid(uv, 4, 3)
    out = torch.nn.functional.grid_sample(img, g, align_corners=False)
    np.testing.assert_allclose(out.flatten().numpy(), [6.0, 0.0], atol=1e-5)


@pytest.mark.parametrize("a,b,err", [(179, -179, 2), (10, 350, 20), (-170, 170, 20), (0, 180, 180),
                                     (45, 45, 0), (720, 0, 0)])
def test_angle_error(a, b, err):
    assert angle_error_deg(np.float64(a), np.float64(b)) == pytest.approx(err)
    assert float(angle_error_deg(torch.tensor(float(a)), torch.tensor(float(b)))) == pytest.approx(err)


def test_wrap_deg_interval():
    a = np.array([180.0, -180.0, 190.0, -190.0, 540.0, 0.0])
    np.testing.assert_allclose(wrap_deg(a), [180, 180, -170, 170, 180, 0])


def test_lateral_longitudinal():
    lat, lon = lateral_longitudinal(np.array([1.0, 2.0]), np.array([0.0, 0.0]), np.pi / 2)  # facing north
    assert lon == pytest.approx(2.0) and lat == pytest.approx(1.0)  # east of a north-facing camera is right


# --------------------------------------------------------------------------------------------
# the fisheye (equidistant) camera and the camera protocol


def test_fisheye_equidistant_hand_values():
    cam = FisheyeCamera.from_fov(200, 200, 180.0)          # f = 100 / (pi / 2) px per radian
    f = 200 / np.pi
    np.testing.assert_allclose(cam.K, [[f, 0, 100], [0, f, 100], [0, 0, 1]])
    pts = np.array([[0.0, 0.0, 5.0],      # on the axis: the image centre
                    [3.0, 0.0, 0.0],      # 90 deg to the right: r = f pi / 2 = the circle's rim
                    [0.0, -2.0, 2.0],     # 45 deg up: r = f pi / 4 above the centre
                    [-1.0, 0.0, -1.0]])   # 135 deg to the left (behind): r = f 3 pi / 4
    uv, rng = cam.project(pts)
    np.testing.assert_allclose(uv, [[100, 100], [200, 100], [100, 50], [-50, 100]], atol=1e-9)
    np.testing.assert_allclose(rng, np.linalg.norm(pts, axis=1))
    _, _, vis = cam.in_view(pts)
    assert list(vis) == [True, False, True, False]   # the rim is at u = 200 = W; behind: > 90 deg


def test_fisheye_round_trip_valid_pixels_and_rays():
    cam = FisheyeCamera.from_fov(96, 64, 190.0)
    uv = np.stack(np.meshgrid(np.arange(96) + 0.5, np.arange(64) + 0.5), -1)
    rays = cam.rays()
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-12)
    theta = np.arccos(np.clip(rays[..., 2], -1, 1))
    np.testing.assert_array_equal(cam.valid_pixels(), theta <= np.deg2rad(95.0))
    back, rng = cam.project(cam.unproject(uv, np.full(uv.shape[:2], 7.0)))
    np.testing.assert_allclose(back, uv, atol=1e-9)
    np.testing.assert_allclose(rng, 7.0)
    # resizing scales K like a pinhole's: the same rays at the same relative positions
    half = cam.resized(48, 32)
    np.testing.assert_allclose(half.rays_at(uv / 2), cam.rays_at(uv), atol=1e-12)
    assert half.fov_deg == cam.fov_deg


@pytest.mark.parametrize("cam", [PinholeCamera(64, 32, pinhole_intrinsics(64, 32, 81.0)),
                                 EquirectCamera(64, 32), FisheyeCamera.from_fov(64, 64, 190.0)])
def test_ground_camera_protocol(cam):
    """meta round trip through the registry, unproject = depth x rays_at, and a batched
    (torch) camera equal to each of its rows."""
    assert GROUND_CAMERAS[cam.model] is type(cam)
    assert ground_camera_from_meta(cam.to_meta()) == cam
    uv = np.array([[10.5, 12.5], [40.25, 3.5], [31.0, 16.0]])
    np.testing.assert_allclose(cam.unproject(uv, np.full(3, 4.0)), 4.0 * cam.rays_at(uv))
    pts = cam.unproject(uv, np.full(3, 4.0))
    _, depth = cam.project(pts)
    np.testing.assert_allclose(depth, 4.0)
    other = cam.resized(cam.width, cam.height)
    batch = stack_cameras([cam, other])
    assert batch.batch_size in (None, 2)
    t = torch.from_numpy(np.stack([pts, pts]))
    uv_b, d_b = batch.project(t)
    for i, c in enumerate((cam, other)):
        np.testing.assert_allclose(uv_b[i].numpy(), c.project(pts)[0], atol=1e-4)
        np.testing.assert_allclose(d_b[i].numpy(), depth, atol=1e-5)
    assert batch.index(torch.tensor([1])).batch_size in (None, 1)


def test_unknown_camera_model_names_the_registry():
    with pytest.raises(ValueError, match="pinhole, equirect, fisheye"):
        ground_camera_from_fov("spherical", 64, 32, 90.0)
