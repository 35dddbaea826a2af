"""The one home of the SPEC's camera models, poses and angles (numpy and torch): the camera
protocol (base), one module per model (pinhole, equirect, fisheye, ortho), their registry
(cameras) and the pose math (poses)."""

from simworld.geometry.base import GroundCamera, pixel_centers, pixel_to_grid, scale_intrinsics
from simworld.geometry.cameras import (
    GROUND_CAMERAS, ground_camera_class, ground_camera_from_fov, ground_camera_from_meta,
    stack_cameras,
)
from simworld.geometry.equirect import (
    EquirectCamera, equirect_project, equirect_rays, equirect_unproject,
)
from simworld.geometry.fisheye import FisheyeCamera, fisheye_project, fisheye_rays
from simworld.geometry.ortho import (
    OrthoCamera, in_central_quarter, ortho_camera_from_meta, ortho_project, ortho_unproject,
)
from simworld.geometry.pinhole import (
    PinholeCamera, pinhole_intrinsics, pinhole_project, pinhole_unproject,
)
from simworld.geometry.poses import (
    angle_error_deg, ground_cam_to_world, ground_T_world_cam, lateral_longitudinal,
    transform_points, world_to_ground_cam, wrap_deg, wrap_rad, yaw_from_R_world_cam,
    yaw_to_R_world_cam, yaw_to_R_world_obj,
)

__all__ = [name for name in dir() if not name.startswith("_")]
