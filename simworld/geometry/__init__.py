"""The one home of the SPEC's camera models, poses and angles (numpy and torch)."""

from simworld.geometry.cameras import (
    GROUND_CAMERAS, EquirectCamera, FisheyeCamera, GroundCamera, OrthoCamera, PinholeCamera,
    equirect_project, equirect_rays, equirect_unproject, fisheye_project, fisheye_rays,
    ground_camera_class, ground_camera_from_fov, ground_camera_from_meta, in_central_quarter,
    ortho_camera_from_meta, ortho_project, ortho_unproject, pinhole_intrinsics, pinhole_project,
    pinhole_unproject, pixel_centers, pixel_to_grid, scale_intrinsics, stack_cameras,
)
from simworld.geometry.poses import (
    angle_error_deg, ground_cam_to_world, ground_T_world_cam, lateral_longitudinal,
    transform_points, world_to_ground_cam, wrap_deg, wrap_rad, yaw_from_R_world_cam,
    yaw_to_R_world_cam, yaw_to_R_world_obj,
)

__all__ = [name for name in dir() if not name.startswith("_")]
