"""The registry of ground camera models (`GROUND_CAMERAS`: meta.json's and the scenario's
`model` -> class) and what works on any of them: construction from a meta.json block or a
field of view, batching (`stack_cameras`). Each model is its own module (pinhole.py,
equirect.py, fisheye.py; ortho.py for the satellite) on the protocol of base.py; adding a
ground camera is a module and an entry here.
"""

from __future__ import annotations

from simworld.geometry.base import GroundCamera
from simworld.geometry.equirect import EquirectCamera
from simworld.geometry.fisheye import FisheyeCamera
from simworld.geometry.pinhole import PinholeCamera

GROUND_CAMERAS: dict[str, type[GroundCamera]] = {
    c.model: c for c in (PinholeCamera, EquirectCamera, FisheyeCamera)}


def ground_camera_class(model: str) -> type[GroundCamera]:
    if model not in GROUND_CAMERAS:
        raise ValueError(f"unknown ground camera model {model!r}; expected one of "
                         f"{', '.join(GROUND_CAMERAS)}")
    return GROUND_CAMERAS[model]


def ground_camera_from_meta(meta: dict) -> GroundCamera:
    """The camera of a meta.json `ground` block."""
    return ground_camera_class(meta["model"]).from_meta(meta)


def ground_camera_from_fov(model: str, width: int, height: int, fov_deg: float) -> GroundCamera:
    """A camera of `model` with square pixels and a centred principal point (scenario files)."""
    return ground_camera_class(model).from_fov(width, height, fov_deg)


def stack_cameras(cams: list[GroundCamera]) -> GroundCamera:
    """One batched camera (torch float32 parameters, leading dim B) of same-model, same-size
    cameras: what a batch carries as 'ground_camera'."""
    kinds = {(type(c), c.width, c.height) for c in cams}
    if len(kinds) != 1:
        raise ValueError(f"a batch mixes ground cameras {sorted(k[0].model for k in kinds)} or "
                         f"their sizes; batch one camera model and size.")
    return type(cams[0]).stack(cams)
