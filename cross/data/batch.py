"""The batch CROSS consumes: a dict of tensors the dataset loader provides.

Keys (B = batch size; all float tensors float32 on one device; metres and radians):

==============  =====================  ======================================================
key             shape / type           meaning
==============  =====================  ======================================================
ground          (B, 3, Hg, Wg) float   RGB in [0, 1]; Hg, Wg multiples of 8. Equirect: Wg = 2 Hg
ground_camera   GroundCamera           the camera of the Hg x Wg tensor, batched (one model
                                       per batch; `simworld.geometry.stack_cameras`: pinhole
                                       and fisheye K as a (B, 3, 3) tensor, SPEC convention)
cam_height      (B,) float             world z of the camera centre (metres above the datum
                                       z = 0); the pose's known fourth coordinate
sat             (B, 3, S, S) float     satellite RGB in [0, 1], north up; S multiple of 8
sat_center      (B, 2) float           world (x, y) of the tile centre, metres
sat_mpp         (B,) float             metres per pixel of the S x S tensor
pose_true       (B, 3) float           ground truth (x, y, yaw): metres, metres, radians (yaw
                                       CCW from east). May be NaN where the supervision does not
                                       give it (weak 2-DoF: x, y NaN; weak 3-DoF: all NaN)
pose_init       (B, 3) float           the noisy initial pose (x, y, yaw), same units
mono_prior      (B, 1, Hg, Wg) float   optional; monocular depth of arbitrary scale (of the
                                       camera's depth_kind: z-depth or range); <= 0 or non-finite
                                       marks pixels without a prior
==============  =====================  ======================================================

Other keys (sample ids, debug images) are allowed and ignored. `check_batch` validates the
structure once at the edge (shapes, dtypes, the camera model) with one clear sentence.
"""

from __future__ import annotations

from typing import Any

import torch

from simworld.geometry import GroundCamera


class BatchError(ValueError):
    """A malformed batch: the message names the key and what was expected."""


def _need(batch: dict, key: str) -> torch.Tensor:
    if key not in batch:
        raise BatchError(f"batch is missing key '{key}'")
    value = batch[key]
    if not torch.is_tensor(value):
        raise BatchError(f"batch['{key}'] must be a tensor, got {type(value).__name__}")
    if not value.is_floating_point():
        raise BatchError(f"batch['{key}'] must be a float tensor, got {value.dtype}")
    return value


def _shape(batch: dict, key: str, shape: tuple) -> None:
    got = tuple(batch[key].shape)
    if len(got) != len(shape) or any(s is not None and g != s for g, s in zip(got, shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise BatchError(f"batch['{key}'] has shape {got}, expected {want}")


def check_batch(batch: dict[str, Any], need_pose_true: bool = False) -> None:
    """Raise BatchError unless `batch` follows the format in this module's docstring."""
    ground = _need(batch, "ground")
    if ground.ndim != 4 or ground.shape[1] != 3:
        raise BatchError(f"batch['ground'] has shape {tuple(ground.shape)}, expected (B, 3, H, W)")
    B, _, H, W = ground.shape
    if H % 8 or W % 8:
        raise BatchError(f"ground image size {H}x{W} must be a multiple of 8")
    cam = batch.get("ground_camera")
    if not isinstance(cam, GroundCamera):
        raise BatchError(f"batch['ground_camera'] must be a simworld.geometry ground camera, got "
                         f"{type(cam).__name__}")
    if (cam.width, cam.height) != (W, H):
        raise BatchError(f"batch['ground_camera'] is {cam.width}x{cam.height}, the ground image "
                         f"{W}x{H}")
    if cam.batch_size not in (None, B):
        raise BatchError(f"batch['ground_camera'] holds {cam.batch_size} cameras, the batch {B}")
    sat = _need(batch, "sat")
    _shape(batch, "sat", (B, 3, None, None))
    if sat.shape[2] != sat.shape[3] or sat.shape[2] % 8:
        raise BatchError(f"satellite image {tuple(sat.shape[2:])} must be square, a multiple of 8")
    for key, shape in (("cam_height", (B,)), ("sat_center", (B, 2)), ("sat_mpp", (B,)),
                       ("pose_init", (B, 3))):
        _need(batch, key)
        _shape(batch, key, shape)
    if "pose_true" in batch or need_pose_true:
        _need(batch, "pose_true")
        _shape(batch, "pose_true", (B, 3))
    if batch.get("mono_prior") is not None:
        _need(batch, "mono_prior")
        _shape(batch, "mono_prior", (B, 1, H, W))


def hide_unsupervised(batch: dict[str, Any], supervision: str) -> dict[str, Any]:
    """A shallow copy of `batch` whose pose_true is NaN where `supervision` may not read it.

    'full': unchanged; 'weak_2dof': x, y hidden (yaw kept); 'weak_3dof': all hidden. The loss
    applies this first, so a weakly supervised run cannot use labels it does not have even if
    the loader provides them.
    """
    if supervision == "full" or batch.get("pose_true") is None:
        return batch
    pose = batch["pose_true"].clone()
    if supervision == "weak_2dof":
        pose[:, :2] = float("nan")
    elif supervision == "weak_3dof":
        pose[:] = float("nan")
    else:
        raise ValueError(f"unknown supervision {supervision!r}")
    return dict(batch, pose_true=pose)
