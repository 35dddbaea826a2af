"""Independent ground truth by ray casting (trimesh + embree), for checking renders.

Works on a triangle soup with per-face labels: `Scene.world_triangles()` or
`simworld.usd.read_usd_triangles(path)`. Rays go through pixel centres exactly as the
SPEC camera models define them (`simworld.geometry`), so a render that agrees with this is
right at pixel centres. Misses give depth 0 and class/instance 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from simworld.geometry import (
    EquirectCamera, GroundCamera, OrthoCamera, PinholeCamera, pixel_centers,
)


@dataclass
class RayHits:
    """Per ray: distance along the (unnormalised) direction t, class, instance, hit mask.
    Shapes follow the query: (...,)."""
    t: np.ndarray          # float64, 0 where missed
    cls: np.ndarray        # uint8
    inst: np.ndarray       # int32
    hit: np.ndarray        # bool


class RayCaster:
    """Nearest-hit ray casting over (vertices (V, 3), faces (F, 3), face_class (F,),
    face_instance (F,))."""

    def __init__(self, vertices, faces, face_class, face_instance):
        self.mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64),
                                    process=False, validate=False)
        self.face_class = np.asarray(face_class, np.uint8)
        self.face_instance = np.asarray(face_instance, np.int32)
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector
            self.ray = RayMeshIntersector(self.mesh, scale_to_box=False)
        except Exception as e:  # embree missing: refuse rather than be unusably slow
            raise RuntimeError("ray casting needs embree (pip install embreex).") from e
        self.zmax = float(self.mesh.vertices[:, 2].max()) if len(self.mesh.vertices) else 0.0

    @classmethod
    def from_scene(cls, scene) -> "RayCaster":
        return cls(*scene.world_triangles())

    def cast(self, origins, directions) -> RayHits:
        """origins, directions: (..., 3) (directions need not be unit; t is in their units)."""
        o = np.asarray(origins, float)
        d = np.asarray(directions, float)
        shape = np.broadcast_shapes(o.shape, d.shape)[:-1]
        o = np.broadcast_to(o, shape + (3,)).reshape(-1, 3)
        d = np.broadcast_to(d, shape + (3,)).reshape(-1, 3)
        n = np.linalg.norm(d, axis=1)
        tri, ray_idx, loc = self.ray.intersects_id(o, d / n[:, None], multiple_hits=False,
                                                    return_locations=True)
        t = np.zeros(len(o))
        cls = np.zeros(len(o), np.uint8)
        inst = np.zeros(len(o), np.int32)
        hit = np.zeros(len(o), bool)
        if len(tri):
            dist = np.linalg.norm(loc - o[ray_idx], axis=1)
            # embree may report several hits per ray on coincident faces: keep the nearest
            order = np.lexsort((dist, ray_idx))
            ray_s, first = np.unique(ray_idx[order], return_index=True)
            sel = order[first]
            t[ray_s] = dist[sel] / n[ray_s]
            cls[ray_s] = self.face_class[tri[sel]]
            inst[ray_s] = self.face_instance[tri[sel]]
            hit[ray_s] = True
        return RayHits(t.reshape(shape), cls.reshape(shape), inst.reshape(shape), hit.reshape(shape))

    # --- camera models (pixel centres; uv optionally a subset (N, 2)) --------------------------
    def ground(self, cam: GroundCamera, T_world_cam, uv=None):
        """Returns (depth of the camera's `depth_kind`, cls, inst) at pixel centres, (H, W), or
        (N,) for given uv: rays_at gives z = 1 rays (t is z-depth) or unit rays (t is range).
        Pixels outside the camera's field of view (`valid_pixels`) read 0."""
        T = np.asarray(T_world_cam, float)
        full = uv is None
        uv = pixel_centers(cam.width, cam.height) if full else np.asarray(uv, float)
        h = self.cast(T[:3, 3], cam.rays_at(uv) @ T[:3, :3].T)
        if full and not cam.valid_pixels().all():
            out = ~cam.valid_pixels()
            h.t[out], h.cls[out], h.inst[out] = 0.0, 0, 0
        return h.t, h.cls, h.inst

    def pinhole(self, cam: PinholeCamera, T_world_cam, uv=None):
        """`ground` of a pinhole: (z-depth, cls, inst)."""
        return self.ground(cam, T_world_cam, uv)

    def equirect(self, cam: EquirectCamera, T_world_cam, uv=None):
        """`ground` of a panorama: (range, cls, inst)."""
        return self.ground(cam, T_world_cam, uv)

    def ortho(self, cam: OrthoCamera, uv=None):
        """Returns (height = world z of the top surface, cls, inst)."""
        xy = cam.pixel_xy() if uv is None else cam.unproject(np.asarray(uv, float))
        z0 = self.zmax + 10.0
        o = np.concatenate([xy, np.full(xy.shape[:-1] + (1,), z0)], axis=-1)
        h = self.cast(o, np.array([0.0, 0.0, -1.0]))
        return np.where(h.hit, z0 - h.t, 0.0), h.cls, h.inst
