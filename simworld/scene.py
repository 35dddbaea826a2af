"""The renderer-neutral scene: what a town hands to renderers, exporters and ray casters.

A `Scene` is a flat list of `SceneObject`s, each one mesh in its own object frame with a world
transform, one semantic class, one instance id and one material (base colour, optional
procedural texture). Nothing here knows about MuJoCo, pyrender or USD; those live in
`simworld.render` and `simworld.export`. Meshes are flat-shaded: vertices are not shared
across faces of different planes, so renderers that derive normals from vertices keep edges
sharp.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from simworld.classes import TRANSIENT_CLASSES


@dataclass
class SceneObject:
    name: str                      # unique within the scene, a valid USD prim name
    semantic_class: int            # SPEC section 2 id
    instance_id: int               # > 0, unique within the town, same in every view
    vertices: np.ndarray           # (N, 3) float64, object frame, metres
    faces: np.ndarray              # (M, 3) int32, counter-clockwise seen from outside
    rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)  # base colour, linear [0, 1]
    texture: str | None = None     # key into Scene.textures, None = flat colour
    texcoords: np.ndarray | None = None  # (N, 2) float, required when texture is set
    T_world_obj: np.ndarray = field(default_factory=lambda: np.eye(4))  # (4, 4) float64

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int32)
        self.T_world_obj = np.asarray(self.T_world_obj, dtype=np.float64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"{self.name}: vertices must be (N, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"{self.name}: faces must be (M, 3), got {self.faces.shape}")
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError(f"{self.name}: face index out of range")
        if self.texture is not None and (self.texcoords is None or len(self.texcoords) != len(self.vertices)):
            raise ValueError(f"{self.name}: texture {self.texture!r} needs one texcoord per vertex")
        if self.instance_id <= 0:
            raise ValueError(f"{self.name}: instance_id must be > 0")

    @property
    def transient(self) -> bool:
        return self.semantic_class in TRANSIENT_CLASSES

    def world_vertices(self) -> np.ndarray:
        """(N, 3) vertices in the world frame."""
        T = self.T_world_obj
        return self.vertices @ T[:3, :3].T + T[:3, 3]


@dataclass
class Scene:
    objects: list[SceneObject]
    textures: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (H, W, 3) uint8
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # xmin, ymin, xmax, ymax

    def __post_init__(self):
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError("scene object names must be unique")
        ids = [o.instance_id for o in self.objects]
        if len(set(ids)) != len(ids):
            raise ValueError("scene instance ids must be unique")
        for o in self.objects:
            if o.texture is not None and o.texture not in self.textures:
                raise ValueError(f"{o.name}: unknown texture {o.texture!r}")

    @property
    def static_objects(self) -> list[SceneObject]:
        return [o for o in self.objects if not o.transient]

    @property
    def transient_objects(self) -> list[SceneObject]:
        return [o for o in self.objects if o.transient]

    def by_instance(self) -> dict[int, SceneObject]:
        return {o.instance_id: o for o in self.objects}

    def with_transients(self, transients: list[SceneObject]) -> "Scene":
        """The same static scene with its transient objects replaced (a ground capture's vehicles)."""
        return Scene(self.static_objects + list(transients), self.textures, self.bounds)

    def with_transforms(self, transforms: dict[int, np.ndarray]) -> "Scene":
        """The same scene with some objects moved: {instance_id: T_world_obj}."""
        objs = [replace(o, T_world_obj=np.asarray(transforms[o.instance_id], float))
                if o.instance_id in transforms else o for o in self.objects]
        return Scene(objs, self.textures, self.bounds)

    def triangle_count(self) -> int:
        return int(sum(len(o.faces) for o in self.objects))

    def world_triangles(self):
        """Concatenated world-frame mesh with per-face labels, for ray casting and checks.

        Returns (vertices (V, 3) float64, faces (F, 3) int64, face_class (F,) uint8,
        face_instance (F,) int32).
        """
        verts, faces, cls, inst = [], [], [], []
        offset = 0
        for o in self.objects:
            verts.append(o.world_vertices())
            faces.append(o.faces.astype(np.int64) + offset)
            cls.append(np.full(len(o.faces), o.semantic_class, np.uint8))
            inst.append(np.full(len(o.faces), o.instance_id, np.int32))
            offset += len(o.vertices)
        if not verts:
            return (np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.uint8),
                    np.zeros(0, np.int32))
        return np.concatenate(verts), np.concatenate(faces), np.concatenate(cls), np.concatenate(inst)
