"""Poses and angles of SPEC section 1 (world x east, y north, z up; yaw CCW from east).

For yaw psi a ground camera's forward axis in world is (cos psi, sin psi, 0), its right axis
(sin psi, -cos psi, 0) and its down axis (0, 0, -1), so R_world_cam has those as columns
(camera x = right, y = down, z = forward). Radians inside code, degrees in files.
"""

from __future__ import annotations

import numpy as np

from simworld.geometry._array import xp


def yaw_to_R_world_cam(yaw):
    """Rotation (..., 3, 3) taking ground-camera coordinates to world, for yaw (...) radians."""
    ns = xp(yaw)
    c, s = ns.cos(yaw), ns.sin(yaw)
    z, o = ns.zeros_like(c), ns.ones_like(c)
    cols_right = ns.stack([s, -c, z], axis=-1)
    cols_down = ns.stack([z, z, -o], axis=-1)
    cols_fwd = ns.stack([c, s, z], axis=-1)
    return ns.stack([cols_right, cols_down, cols_fwd], axis=-1)


def ground_T_world_cam(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """4x4 T_world_cam of a level ground camera at (x, y, z) with yaw (radians)."""
    T = np.eye(4)
    T[:3, :3] = yaw_to_R_world_cam(np.float64(yaw))
    T[:3, 3] = (x, y, z)
    return T


def yaw_to_R_world_obj(yaw) -> np.ndarray:
    """Rotation (3, 3) of an object (x forward, y left, z up) turned by yaw (radians) about z."""
    c, s = float(np.cos(yaw)), float(np.sin(yaw))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_from_R_world_cam(R) -> float:
    """Yaw (radians) of a camera's optical axis projected on the ground plane."""
    fwd = np.asarray(R)[:3, 2]
    return float(np.arctan2(fwd[1], fwd[0]))


def ground_cam_to_world(points_cam, x, y, z, yaw):
    """Camera-frame points (..., N, 3) to world under level poses broadcast over (...).

    x, y, z, yaw: arrays (...) (yaw in radians). The workhorse of hypothesis scoring: with
    points (B, 1, N, 3) and poses (B, K) it gives world points (B, K, N, 3).
    """
    ns = xp(points_cam, yaw)
    c, s = ns.cos(yaw)[..., None], ns.sin(yaw)[..., None]
    Xc, Yc, Zc = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    wx = s * Xc + c * Zc + x[..., None]
    wy = -c * Xc + s * Zc + y[..., None]
    wz = -Yc + z[..., None]
    return ns.stack([wx, wy, wz], axis=-1)


def world_to_ground_cam(points_world, x, y, z, yaw):
    """Inverse of `ground_cam_to_world` with the same broadcasting."""
    ns = xp(points_world, yaw)
    c, s = ns.cos(yaw)[..., None], ns.sin(yaw)[..., None]
    dx = points_world[..., 0] - x[..., None]
    dy = points_world[..., 1] - y[..., None]
    dz = points_world[..., 2] - z[..., None]
    return ns.stack([s * dx - c * dy, -dz, c * dx + s * dy], axis=-1)


def transform_points(T, points):
    """Apply a 4x4 (..., 4, 4) transform to points (..., N, 3)."""
    return points @ T[..., :3, :3].swapaxes(-1, -2) + T[..., None, :3, 3]


# ---------------------------------------------------------------------------------------------
# angles


def wrap_deg(a):
    """Wrap degrees to (-180, 180]."""
    ns = xp(a)
    return 180.0 - ns.remainder(180.0 - a, 360.0)


def wrap_rad(a):
    """Wrap radians to (-pi, pi]."""
    ns = xp(a)
    return ns.pi - ns.remainder(ns.pi - a, 2.0 * ns.pi)


def angle_error_deg(a, b):
    """SPEC orientation error abs((a - b + 180) mod 360 - 180) with a floor modulo, in [0, 180]."""
    ns = xp(a, b)
    return ns.abs(ns.remainder(a - b + 180.0, 360.0) - 180.0)


def lateral_longitudinal(pred_xy, true_xy, true_yaw):
    """Position error split along the true heading: (lateral, longitudinal), both signed.

    Longitudinal is along the forward axis (cos yaw, sin yaw); lateral along the right axis
    (sin yaw, -cos yaw). yaw in radians; xy (..., 2).
    """
    ns = xp(pred_xy, true_yaw)
    d = pred_xy - true_xy
    c, s = ns.cos(true_yaw), ns.sin(true_yaw)
    lon = d[..., 0] * c + d[..., 1] * s
    lat = d[..., 0] * s - d[..., 1] * c
    return lat, lon
