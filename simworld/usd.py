"""Scenes to and from USD (SPEC section 3): `write_scene_usd` and `read_usd_triangles`.

Layout written: up axis Z, metersPerUnit 1, default prim /Town, one Xform scope per class
(/Town/<class name>), one UsdGeom.Mesh per SceneObject (/Town/<class>/<object name>) with its
object-frame points (point3f), a matrix xformOp = T_world_obj, displayColor, primvars:st
(when textured), subdivisionScheme none, and int attributes semantic:class and
semantic:instance. The reader accepts any SPEC-conformant file: it composes world transforms,
inherits semantic attributes from ancestors, honours instance proxies, metersPerUnit, a Y up
axis and left-handed orientation, and fan-triangulates polygons.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from simworld.classes import CLASSES
from simworld.scene import Scene

SEM_CLASS = "semantic:class"
SEM_INSTANCE = "semantic:instance"


def _atomic_target(path: Path) -> Path:
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


def write_scene_usd(scene: Scene, path: str | os.PathLike) -> Path:
    """Write `scene` as a .usdc (atomically: temporary name, then rename)."""

    path = Path(path)
    if path.suffix != ".usdc":
        raise ValueError(f"scene USD path must end in .usdc, got {path}")
    tmp = _atomic_target(path)
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Town")
    stage.SetDefaultPrim(root.GetPrim())
    scopes = {}
    for o in scene.objects:
        cname = CLASSES.get(o.semantic_class, f"class{o.semantic_class}")
        if cname not in scopes:
            scopes[cname] = UsdGeom.Scope.Define(stage, f"/Town/{cname}")
        mesh = UsdGeom.Mesh.Define(stage, f"/Town/{cname}/{o.name}")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(o.vertices, np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(o.faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(o.faces.ravel(), np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr(False)
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, o.rgb))]))
        if o.texture is not None and o.texcoords is not None:
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                         UsdGeom.Tokens.vertex)
            pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(o.texcoords, np.float32)))
            mesh.GetPrim().CreateAttribute("simworld:texture", Sdf.ValueTypeNames.String).Set(o.texture)
        if not np.array_equal(o.T_world_obj, np.eye(4)):
            mesh.AddTransformOp().Set(Gf.Matrix4d(np.asarray(o.T_world_obj, float).T.tolist()))
        prim = mesh.GetPrim()
        prim.CreateAttribute(SEM_CLASS, Sdf.ValueTypeNames.Int).Set(int(o.semantic_class))
        prim.CreateAttribute(SEM_INSTANCE, Sdf.ValueTypeNames.Int).Set(int(o.instance_id))
    xmin, ymin, xmax, ymax = scene.bounds
    root.GetPrim().SetCustomDataByKey("simworld:bounds", Vt.DoubleArray([xmin, ymin, xmax, ymax]))
    path.parent.mkdir(parents=True, exist_ok=True)
    if not layer.Export(str(tmp)):
        raise OSError(f"could not write {tmp}")
    os.replace(tmp, path)
    return path


def _inherited_int(prim, name: str, default: int) -> int:
    p = prim
    while p and p.IsValid():
        a = p.GetAttribute(name)
        if a and a.HasAuthoredValue():
            return int(a.Get())
        p = p.GetParent()
    return default


def read_usd_triangles(path: str | os.PathLike):
    """All meshes of a USD file as one world-frame triangle soup with labels.

    Returns (vertices (V, 3) float64 world metres, faces (F, 3) int64, face_class (F,) uint8,
    face_instance (F,) int32); faces keep each polygon's winding (fan from its first vertex).
    """

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise OSError(f"cannot open USD file {path}")
    mpu = UsdGeom.GetStageMetersPerUnit(stage) or 1.0
    up = UsdGeom.GetStageUpAxis(stage)
    fix = np.eye(4)
    if up == UsdGeom.Tokens.y:      # Y-up to Z-up: (x, y, z) -> (x, -z, y)
        fix = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    V, F, C, I = [], [], [], []
    off = 0
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility() == UsdGeom.Tokens.invisible:
            continue
        mesh = UsdGeom.Mesh(prim)
        pts = mesh.GetPointsAttr().Get()
        counts = mesh.GetFaceVertexCountsAttr().Get()
        idx = mesh.GetFaceVertexIndicesAttr().Get()
        if pts is None or counts is None or idx is None or len(pts) == 0:
            continue
        pts = np.asarray(pts, np.float64)
        counts = np.asarray(counts, np.int64)
        idx = np.asarray(idx, np.int64)
        M = np.asarray(cache.GetLocalToWorldTransform(prim), np.float64)   # row-vector convention
        w = np.c_[pts, np.ones(len(pts))] @ M @ fix.T
        w = w[:, :3] / w[:, 3:4] * mpu
        tris = _fan(counts, idx)
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            tris = tris[:, [0, 2, 1]]
        if np.linalg.det(M[:3, :3]) < 0:      # mirroring transforms flip the winding
            tris = tris[:, [0, 2, 1]]
        V.append(w)
        F.append(tris + off)
        C.append(np.full(len(tris), _inherited_int(prim, SEM_CLASS, 0), np.uint8))
        I.append(np.full(len(tris), _inherited_int(prim, SEM_INSTANCE, 0), np.int32))
        off += len(w)
    if not V:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.uint8), np.zeros(0, np.int32)
    return np.concatenate(V), np.concatenate(F), np.concatenate(C), np.concatenate(I)


def _fan(counts: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given faceVertexCounts / faceVertexIndices: (T, 3) int64."""
    counts = counts[counts >= 3] if (counts < 3).any() else counts
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    if (counts == 3).all():
        return idx.reshape(-1, 3)
    ntri = counts - 2
    poly = np.repeat(np.arange(len(counts)), ntri)
    k = np.arange(ntri.sum()) - np.repeat(np.cumsum(ntri) - ntri, ntri)   # 0..n-3 within polygon
    s = starts[poly]
    return np.stack([idx[s], idx[s + k + 1], idx[s + k + 2]], 1)


def scene_usd_bytes(scene: Scene) -> bytes:
    """The exact bytes `write_scene_usd` writes (via a private temporary directory)."""

    with tempfile.TemporaryDirectory() as d:
        p = write_scene_usd(scene, Path(d) / "scene.usdc")
        return p.read_bytes()
