"""The batch CROSS consumes: one typed `Batch` (defined here once), built by the loader's
`collate` (cross/data/loader.py) and by `cross.to_batch` (cross/data/pairs.py).

B = batch size; float tensors float32 on one device; metres and radians; world frame and pose
conventions of SPEC section 1 (yaw CCW from east). `check_batch` validates a batch once, at
the model's edge (`CrossModel.prepare`), with one sentence naming the field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional

import torch

from simworld.geometry import GroundCamera


@dataclass
class Batch:
    ground: torch.Tensor                  # (B, 3, Hg, Wg) RGB in [0, 1]; Hg, Wg multiples of 8
    ground_camera: GroundCamera           # the Hg x Wg tensor's camera, batched (one model per
                                          # batch; `stack_cameras`: K as a (B, 3, 3) tensor)
    # what the model reads besides the ground image (`check_batch` requires them; a loader
    # asked for fewer keys, e.g. for an analysis, leaves the others None)
    cam_height: Optional[torch.Tensor] = None    # (B,) world z of the camera centre
    sat: Optional[torch.Tensor] = None           # (B, 3, S, S) satellite RGB in [0, 1], north up
    sat_center: Optional[torch.Tensor] = None    # (B, 2) world (x, y) of the tile centre
    sat_mpp: Optional[torch.Tensor] = None       # (B,) metres per pixel of the S x S tensor
    pose_init: Optional[torch.Tensor] = None     # (B, 3) the noisy initial pose (x, y, yaw)
    # ground truth (x, y, yaw); NaN where the supervision does not give it (weak 2-DoF: x, y;
    # weak 3-DoF: all) - `hide_unsupervised`
    pose_true: Optional[torch.Tensor] = None
    # (B, 1, Hg, Wg) monocular depth of unknown scale (the camera's depth_kind); <= 0 or
    # non-finite: no prior there
    mono_prior: Optional[torch.Tensor] = None
    # Exact labels riding along for health figures, analyses and oracles (never read by the
    # loss): (B, 1, Hg, Wg) depth, (B, Hg, Wg) uint8 classes and int32 instances, (B, 1, S, S)
    # satellite height and (B, S, S) uint8 classes.
    ground_depth: Optional[torch.Tensor] = None
    ground_semantic: Optional[torch.Tensor] = None
    ground_instance: Optional[torch.Tensor] = None
    sat_height: Optional[torch.Tensor] = None
    sat_semantic: Optional[torch.Tensor] = None
    sample_id: Optional[list[str]] = None  # (B,) dataset sample ids

    @property
    def size(self) -> int:
        return self.ground.shape[0]

    def tensors(self) -> dict[str, torch.Tensor]:
        """The tensor fields that are set."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if torch.is_tensor(getattr(self, f.name))}

    def replace(self, **changes) -> "Batch":
        return dataclasses.replace(self, **changes)

    def to(self, device) -> "Batch":
        """Every tensor and the camera on `device`."""
        moved = {k: v.to(device, non_blocking=True) for k, v in self.tensors().items()}
        return self.replace(ground_camera=self.ground_camera.to(device), **moved)

    def index(self, idx) -> "Batch":
        """Rows `idx` (a slice, an index tensor or a list) of every field."""
        rows = {k: v[idx] for k, v in self.tensors().items()}
        ids = self.sample_id
        if ids is not None:
            sel = range(len(ids))[idx] if isinstance(idx, slice) else \
                [int(i) for i in torch.as_tensor(idx).reshape(-1)]
            ids = [ids[i] for i in sel]
        return self.replace(ground_camera=self.ground_camera.index(idx), sample_id=ids, **rows)


# The fields the model reads (what a loader asked for `keys=BATCH_KEYS` provides).
BATCH_KEYS = ("ground", "ground_camera", "cam_height", "sat", "sat_center", "sat_mpp", "pose_true",
              "pose_init", "mono_prior")


class BatchError(ValueError):
    """A malformed batch: the message names the key and what was expected."""


def _need(batch: Batch, key: str) -> torch.Tensor:
    value = getattr(batch, key)
    if value is None:
        raise BatchError(f"batch.{key} is missing")
    if not torch.is_tensor(value):
        raise BatchError(f"batch.{key} must be a tensor, got {type(value).__name__}")
    if not value.is_floating_point():
        raise BatchError(f"batch.{key} must be a float tensor, got {value.dtype}")
    return value


def _shape(batch: Batch, key: str, shape: tuple) -> None:
    got = tuple(getattr(batch, key).shape)
    if len(got) != len(shape) or any(s is not None and g != s for g, s in zip(got, shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise BatchError(f"batch.{key} has shape {got}, expected {want}")


def check_batch(batch: Batch, need_pose_true: bool = False) -> None:
    """Raise BatchError unless `batch` is a `Batch` with consistent shapes and camera."""
    if not isinstance(batch, Batch):
        raise BatchError(f"a batch must be a cross.data.batch.Batch, got {type(batch).__name__}")
    ground = _need(batch, "ground")
    if ground.ndim != 4 or ground.shape[1] != 3:
        raise BatchError(f"batch.ground has shape {tuple(ground.shape)}, expected (B, 3, H, W)")
    B, _, H, W = ground.shape
    if H % 8 or W % 8:
        raise BatchError(f"ground image size {H}x{W} must be a multiple of 8")
    cam = batch.ground_camera
    if not isinstance(cam, GroundCamera):
        raise BatchError(f"batch.ground_camera must be a simworld.geometry ground camera, got "
                         f"{type(cam).__name__}")
    if (cam.width, cam.height) != (W, H):
        raise BatchError(f"batch.ground_camera is {cam.width}x{cam.height}, the ground image "
                         f"{W}x{H}")
    if cam.batch_size not in (None, B):
        raise BatchError(f"batch.ground_camera holds {cam.batch_size} cameras, the batch {B}")
    sat = _need(batch, "sat")
    _shape(batch, "sat", (B, 3, None, None))
    if sat.shape[2] != sat.shape[3] or sat.shape[2] % 8:
        raise BatchError(f"satellite image {tuple(sat.shape[2:])} must be square, a multiple of 8")
    for key, shape in (("cam_height", (B,)), ("sat_center", (B, 2)), ("sat_mpp", (B,)),
                       ("pose_init", (B, 3))):
        _need(batch, key)
        _shape(batch, key, shape)
    if batch.pose_true is not None or need_pose_true:
        _need(batch, "pose_true")
        _shape(batch, "pose_true", (B, 3))
    if batch.mono_prior is not None:
        _need(batch, "mono_prior")
        _shape(batch, "mono_prior", (B, 1, H, W))


def hide_unsupervised(batch: Batch, supervision: str) -> Batch:
    """`batch` with pose_true NaN where `supervision` may not read it.

    'full': unchanged; 'weak_2dof': x, y hidden (yaw kept); 'weak_3dof': all hidden. The loss
    applies this first, so a weakly supervised run cannot use labels it does not have even if
    the loader provides them.
    """
    if supervision == "full" or batch.pose_true is None:
        return batch
    pose = batch.pose_true.clone()
    if supervision == "weak_2dof":
        pose[:, :2] = float("nan")
    elif supervision == "weak_3dof":
        pose[:] = float("nan")
    else:
        raise ValueError(f"unknown supervision {supervision!r}")
    return batch.replace(pose_true=pose)
