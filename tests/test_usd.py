"""USD export: round trip against the scene, SPEC stage metadata, byte-identical output, and
a reader that handles any conformant file (ancestors' semantics, transforms, polygons)."""

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from simworld.town import TownConfig, build_town
from simworld.town.io import town_files, write_mjcf, write_town_json
from simworld.usd import read_usd_triangles, scene_usd_bytes, write_scene_usd


@pytest.fixture(scope="module")
def town():
    return build_town(TownConfig(style="village", size_m=120), 4)


def test_round_trip_equals_scene(town, tmp_path):
    p = write_scene_usd(town.scene, tmp_path / "scene.usdc")
    V, F, C, I = read_usd_triangles(p)
    V0, F0, C0, I0 = town.scene.world_triangles()
    assert len(F) == len(F0) and sorted(set(I)) == sorted(set(I0))
    for iid in np.unique(I0):
        a, b = V[F[I == iid]], V0[F0[I0 == iid]]
        np.testing.assert_allclose(a, b, atol=2e-5 * (1 + np.abs(b).max()))
        assert (C[I == iid] == C0[I0 == iid][0]).all()


def test_stage_metadata_and_attributes(town, tmp_path):
    p = write_scene_usd(town.scene, tmp_path / "scene.usdc")
    st = Usd.Stage.Open(str(p))
    assert UsdGeom.GetStageUpAxis(st) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(st) == 1.0
    meshes = [q for q in st.Traverse() if q.IsA(UsdGeom.Mesh)]
    assert len(meshes) == len(town.scene.objects)
    by = {o.name: o for o in town.scene.objects}
    for q in meshes:
        o = by[q.GetName()]
        assert q.GetAttribute("semantic:class").Get() == o.semantic_class
        assert q.GetAttribute("semantic:instance").Get() == o.instance_id
        assert UsdGeom.Mesh(q).GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none


def test_byte_identical(town, tmp_path):
    a = write_scene_usd(town.scene, tmp_path / "a.usdc").read_bytes()
    b = write_scene_usd(town.scene, tmp_path / "b.usdc").read_bytes()
    again = build_town(TownConfig(style="village", size_m=120), 4)
    assert a == b == scene_usd_bytes(again.scene)
    f1, f2 = town_files(town), town_files(again)
    assert f1 == f2 and set(f1) == {"scene.usdc", "town.json", "vehicles.mjcf.xml"}
    write_town_json(town, tmp_path / "town.json")
    write_mjcf(town, tmp_path / "v.xml")
    assert (tmp_path / "town.json").read_bytes() == f1["town.json"]
    assert not list(tmp_path.glob(".*tmp*"))


def test_reader_on_foreign_conformant_file(tmp_path):
    p = str(tmp_path / "foreign.usdc")
    st = Usd.Stage.CreateNew(p)
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    grp = UsdGeom.Xform.Define(st, "/W/grp")
    grp.AddTranslateOp().Set(Gf.Vec3d(10, 0, 0))
    grp.GetPrim().CreateAttribute("semantic:class", Sdf.ValueTypeNames.Int).Set(3)
    grp.GetPrim().CreateAttribute("semantic:instance", Sdf.ValueTypeNames.Int).Set(42)
    m = UsdGeom.Mesh.Define(st, "/W/grp/quad")
    m.AddRotateZOp().Set(90.0)
    m.CreatePointsAttr(Vt.Vec3fArray([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]))
    m.CreateFaceVertexCountsAttr([4])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    # an instanceable reference to a prototype carrying its own class
    proto = UsdGeom.Xform(st.CreateClassPrim("/Proto"))   # abstract: only drawn through instances
    pm = UsdGeom.Mesh.Define(st, "/Proto/tri")
    pm.CreatePointsAttr(Vt.Vec3fArray([(0, 0, 0), (1, 0, 0), (0, 1, 0)]))
    pm.CreateFaceVertexCountsAttr([3])
    pm.CreateFaceVertexIndicesAttr([0, 1, 2])
    proto.GetPrim().CreateAttribute("semantic:class", Sdf.ValueTypeNames.Int).Set(4)
    inst = UsdGeom.Xform.Define(st, "/W/inst")
    inst.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    inst.GetPrim().GetReferences().AddInternalReference("/Proto")
    inst.GetPrim().SetInstanceable(True)
    st.GetRootLayer().Save()
    V, F, C, I = read_usd_triangles(p)
    quad = F[(C == 3)]
    assert len(quad) == 2 and (I[C == 3] == 42).all()
    np.testing.assert_allclose(np.sort(V[quad].reshape(-1, 3), axis=0)[[0, -1]],
                               [[9, 0, 0], [10, 1, 0]], atol=1e-6)
    n = np.cross(V[quad[:, 1]] - V[quad[:, 0]], V[quad[:, 2]] - V[quad[:, 0]])
    assert (n[:, 2] > 0).all()                   # winding kept through the fan
    tri = F[C == 4]
    assert len(tri) >= 1 and np.allclose(V[tri][..., 2], 5.0)
