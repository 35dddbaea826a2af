"""Wide central cameras (equirect panoramas, fisheyes) from six cube faces (notes/rendering.md,
"Panoramas").

Each face is a 90-degree pinhole of F pixels (F = W/4 for a panorama: its angular resolution;
`face_size` in general) rendered with a 1-pixel guard band, i.e. (F + 2)^2 pixels with the same
focal length F/2, so that bilinear lookups near a face edge stay inside that face. Per camera
pixel centre: the face whose axis is closest to the ray (the camera's own `rays()`), the
face-pixel position through `simworld.geometry` (pinhole_project), then
- RGB: bilinear (cv2.remap on the face atlas);
- labels: nearest face pixel;
- depth: inverse z-depth (affine in image coordinates across a plane) stepped from the nearest
  face pixel with one-sided differences to same-instance neighbours, kept only where the step
  neither doubles nor halves the depth (one instance can show at two depths); range =
  z / (ray . axis).
Pixels the camera's `valid_pixels()` excludes (a fisheye's corners) are void (depth 0, class
and instance 0); the renderer paints them black, not sky, as a real fisheye records them.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from simworld.geometry import GroundCamera, PinholeCamera

# R_cam_face: columns = the face camera's x, y, z axes in the panorama's (OpenCV) camera frame.
FACE_ROTATIONS = [
    np.array(cols, float).T for cols in (
        [(1, 0, 0), (0, 1, 0), (0, 0, 1)],     # front
        [(0, 0, -1), (0, 1, 0), (1, 0, 0)],    # right
        [(-1, 0, 0), (0, 1, 0), (0, 0, -1)],   # back
        [(0, 0, 1), (0, 1, 0), (-1, 0, 0)],    # left
        [(1, 0, 0), (0, 0, 1), (0, -1, 0)],    # up
        [(1, 0, 0), (0, 0, -1), (0, 1, 0)],    # down
    )
]


def face_size(cam: GroundCamera) -> int:
    """Cube face pixels (a face spans pi / 2) at the camera's finest angular resolution
    (`px_per_rad`): W/4 for a panorama; at least 8."""
    return max(int(math.ceil(math.pi / 2.0 * cam.px_per_rad - 1e-9)), 8)


def framebuffer_px(cam: GroundCamera) -> int:
    """Off-screen framebuffer side a ground render of `cam` needs (its image, or its cube faces
    with the guard band)."""
    if cam.direct_render:
        return max(cam.width, cam.height)
    return max(cam.width, cam.height, face_size(cam) + 2)


class CubeRemap:
    """Precomputed lookup from a central camera's W x H image into six guarded faces (atlas
    stacked vertically: face k occupies rows [k G, (k + 1) G), G = F + 2)."""

    def __init__(self, cam: GroundCamera):
        width, height = cam.width, cam.height
        F = face_size(cam)
        G = F + 2
        self.width, self.height, self.face, self.gsize = width, height, F, G
        self.fovy = float(2.0 * np.arctan(G / F))
        K = np.array([[F / 2.0, 0.0, G / 2.0], [0.0, F / 2.0, G / 2.0], [0.0, 0.0, 1.0]])
        self.face_cam = PinholeCamera(G, G, K)
        rays = cam.rays().reshape(-1, 3)                              # (N, 3) unit
        axes = np.stack([R[:, 2] for R in FACE_ROTATIONS])            # (6, 3)
        k = np.argmax(rays @ axes.T, axis=1)                          # face per pixel
        p_face = np.einsum("nij,ni->nj", np.stack(FACE_ROTATIONS)[k], rays)  # R^T ray
        uv, z = self.face_cam.project(p_face)
        self.cos = z.reshape(height, width)                           # ray . face axis
        # continuous -> index coordinates (pixel centre i + 0.5 is index i)
        x = np.clip(uv[:, 0] - 0.5, 0.0, G - 1.0)
        y = np.clip(uv[:, 1] - 0.5, 0.0, G - 1.0) + k * G
        self.map_x = x.reshape(height, width).astype(np.float32)
        self.map_y = y.reshape(height, width).astype(np.float32)
        # nearest: the face pixel that contains the point
        xn = np.clip(np.floor(uv[:, 0]), 0, G - 1).astype(np.int64)
        yn = np.clip(np.floor(uv[:, 1]), 0, G - 1).astype(np.int64) + k * G
        n = (yn * G + xn).reshape(height, width)
        # offset of the sample from the nearest pixel's centre, in pixels ([-0.5, 0.5))
        dx = (uv[:, 0] - (xn + 0.5)).reshape(height, width)
        dy = (uv[:, 1] - (np.clip(np.floor(uv[:, 1]), 0, G - 1) + 0.5)).reshape(height, width)
        A = 6 * G * G                                                 # atlas size
        i32 = lambda a: np.ascontiguousarray(a, np.int32)  # half the index bandwidth of int64
        self.near = i32(n)
        # index into [forward-preferred; backward-preferred] gradient tables: prefer the
        # neighbour on the sample's side of the nearest pixel centre
        self.gx_idx = i32(n + (dx < 0) * A)
        self.gy_idx = i32(n + (dy < 0) * A)
        self.dx = dx.astype(np.float32)
        self.dy = dy.astype(np.float32)
        self.inv_cos = (1.0 / self.cos).astype(np.float32)
        valid = cam.valid_pixels()
        self.invalid = None if valid.all() else ~valid

    @staticmethod
    def _gradients(q2, inst2, axis):
        """[forward-preferred; backward-preferred] one-sided differences of q2 along axis
        (1 = x, 0 = y) between same-instance neighbours, 0 where neither neighbour matches.
        Returns a flat (2 * q2.size,) float32 table."""
        sl = lambda a, b: (slice(None), slice(a, b)) if axis == 1 else (slice(a, b), slice(None))
        okf = (inst2[sl(1, None)] == inst2[sl(None, -1)]).astype(np.float32)
        dq = q2[sl(1, None)] - q2[sl(None, -1)]
        np.nan_to_num(dq, copy=False, nan=0.0, posinf=0.0, neginf=0.0)  # void: 1/z = inf
        dq *= okf
        # float arithmetic instead of boolean masks: this runs on every panorama
        out = np.zeros((2, 2) + q2.shape, np.float32)  # [fwd/bwd table][value, valid]
        out[0, 0][sl(None, -1)] = dq
        out[0, 1][sl(None, -1)] = okf
        out[1, 0][sl(1, None)] = dq
        out[1, 1][sl(1, None)] = okf
        fwd, fv, bwd, bv = out[0, 0], out[0, 1], out[1, 0], out[1, 1]
        res = np.empty((2,) + q2.shape, np.float32)
        res[0] = fwd + bwd * (1.0 - fv)      # forward if it matches, else backward (or 0)
        res[1] = bwd + fwd * (1.0 - bv)
        return res.reshape(-1)

    def assemble(self, faces):
        """faces: six RawView of G x G. Returns (rgb | None, range float32, inst, cls), (H, W)."""
        inst2 = np.concatenate([f.inst for f in faces])               # (6G, G) atlas
        cls_a = np.concatenate([f.cls.reshape(-1) for f in faces])
        z2 = np.concatenate([f.zdepth for f in faces]).astype(np.float32)
        n = self.near
        inst = inst2.reshape(-1)[n]
        cls = cls_a[n]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            q2 = np.float32(1.0) / z2                                 # inverse z-depth
            q0 = q2.reshape(-1)[n]
            # 1/z is affine in face-image coordinates across a plane: step from the nearest
            # pixel with one-sided differences to a same-instance neighbour (the one on the
            # sample's side first, else the other), so surfaces are exact up to label edges.
            q = q0
            for axis, idx, off in ((1, self.gx_idx, self.dx), (0, self.gy_idx, self.dy)):
                g = self._gradients(q2, inst2, axis)
                q = q + g[idx] * off
            # One instance is not always one plane: through a gap the same terrain or road can
            # lie at 80 m in one face row and 300 m in the next, and stepping from the far pixel
            # away from the near one crossed 1/z = 0 (ranges of 2-626 km, or 0 on a labelled
            # pixel). Within half a pixel a visible surface's depth neither doubles nor halves
            # but at the horizon itself, so a step outside that keeps the nearest face pixel's.
            q = np.where((q >= np.float32(0.5) * q0) & (q <= np.float32(2.0) * q0), q, q0)
            rng = np.where((inst != 0) & (q > 0), self.inv_cos / q, np.float32(0.0))
        rgb = None
        if faces[0].rgb is not None:
            atlas = np.concatenate([f.rgb for f in faces])
            rgb = cv2.remap(atlas, self.map_x, self.map_y, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        if self.invalid is not None:   # outside the camera's field of view: void
            rng[self.invalid], inst[self.invalid], cls[self.invalid] = 0.0, 0, 0
        return rgb, rng, inst, cls
