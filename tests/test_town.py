"""Procedural towns: determinism, style differences, layout and geometry rules."""

import json
import re

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from simworld.classes import BUILDING, DEVELOPED, ROAD, TERRAIN, TREE, VEHICLE
from simworld.config import ConfigError, validate
from simworld.town import STYLES, TownConfig, build_town
from simworld.town.build import DEVELOPED_DZ, ROAD_DZ

SIZE = 130.0


@pytest.fixture(scope="module")
def towns():
    return {s: build_town(TownConfig(style=s, size_m=SIZE), 7) for s in STYLES}


def _scene_arrays(scene):
    out = []
    for o in scene.objects:
        out += [o.name, o.semantic_class, o.instance_id, o.vertices, o.faces, o.rgb, o.texture,
                o.texcoords, o.T_world_obj]
    return out


def _equal(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return a is not None and b is not None and a.shape == b.shape and np.array_equal(a, b)
    return a == b


def test_config_validation():
    with pytest.raises(ConfigError, match="style"):
        validate(TownConfig, {"style": "metropolis"}, "town.yaml")
    with pytest.raises(ConfigError, match="size_m"):
        validate(TownConfig, {"size_m": 10}, "town.yaml")
    with pytest.raises(ConfigError, match="unknown key"):
        validate(TownConfig, {"colour": "red"}, "town.yaml")


def test_same_seed_identical_different_seed_differs(towns):
    a = towns["suburb"]
    b = build_town(TownConfig(style="suburb", size_m=SIZE), 7)
    xa, xb = _scene_arrays(a.scene), _scene_arrays(b.scene)
    assert len(xa) == len(xb) and all(_equal(p, q) for p, q in zip(xa, xb))
    assert sorted(a.scene.textures) == sorted(b.scene.textures)
    assert all(np.array_equal(a.scene.textures[k], b.scene.textures[k]) for k in a.scene.textures)
    assert json.dumps(a.layout) == json.dumps(b.layout)
    assert a.mjcf == b.mjcf and a.town_id == b.town_id
    c = build_town(TownConfig(style="suburb", size_m=SIZE), 8)
    assert c.town_id != a.town_id
    va, _, _, _ = a.scene.world_triangles()
    vc, _, _, _ = c.scene.world_triangles()
    assert va.shape != vc.shape or not np.allclose(va, vc)


def test_styles_differ(towns):
    area = SIZE * SIZE

    def stats(t):
        h = np.median([b.eave_z - b.base_z for b in t.buildings])
        cover = sum(b.footprint.area for b in t.buildings) / area
        width = np.mean([e.width for e in t.network.edges])
        return h, cover, width, t.sidewalk_area.area, len(t.trees) / area

    s, d, v = (stats(towns[k]) for k in ("suburb", "downtown", "village"))
    assert d[0] > 2 * s[0] and d[0] > 2 * v[0]          # downtown is tall
    assert d[1] > 1.5 * s[1] and s[1] > v[1] * 0.8      # and dense
    assert d[2] > s[2] > v[2]                            # road widths
    assert v[3] == 0 and d[3] > s[3] > 0                 # village lanes have no sidewalks
    assert v[4] > d[4]                                   # village is greener
    assert all(len(t.buildings) > 5 and len(t.trees) > 5 for t in towns.values())


def test_layouts_grid_and_irregular(towns):
    sub, vil = towns["suburb"].network, towns["village"].network
    half = SIZE / 2
    inside = np.all(np.abs(sub.nodes) < half, axis=1)
    deg = sub.degree()
    assert (deg[inside] == 3).any()                      # T-junctions
    big = build_town(TownConfig(style="suburb", size_m=260), 3).network
    inside_b = np.all(np.abs(big.nodes) < 130, axis=1)
    assert (big.degree()[inside_b] == 1).any() and big.turnarounds    # cul-de-sacs
    assert sum(len(e.polyline) > 2 for e in vil.edges) >= 5            # curved streets
    assert len(set(e.width for e in sub.edges)) > 2                    # varying widths
    assert not (vil.plazas.is_empty)


def test_buildings_clear_of_streets_and_each_other(towns):
    for t in towns.values():
        street = shapely.union_all([t.road_area, t.sidewalk_area])
        fps = [b.footprint for b in t.buildings]
        for fp in fps:
            assert fp.is_valid and fp.exterior.is_ccw
            assert fp.intersection(t.road_area).area < 1e-6
            assert fp.distance(street) > 0.3
        for i in range(len(fps)):
            for j in range(i + 1, len(fps)):
                assert not fps[i].intersects(fps[j])


def test_trees_not_on_roads_and_clear_of_buildings(towns):
    for t in towns.values():
        bu = shapely.union_all([b.footprint for b in t.buildings])
        for tr in t.trees:
            trunk = Point(tr.x, tr.y).buffer(tr.trunk_r)
            assert not trunk.intersects(t.road_area)
            assert Point(tr.x, tr.y).distance(bu) > tr.crown_r
        xy = np.array([(tr.x, tr.y) for tr in t.trees])
        r = np.array([tr.crown_r for tr in t.trees])
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert (d > r[:, None] + r[None]).all()           # crowns never interpenetrate


def test_ids_names_and_flat_meshes(towns):
    name_ok = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
    for t in towns.values():
        objs = t.scene.objects
        ids = [o.instance_id for o in objs]
        assert len(set(ids)) == len(ids) and min(ids) > 0 and max(ids) < 65536
        assert {o.semantic_class for o in objs} == {ROAD, DEVELOPED, BUILDING, TREE, TERRAIN, VEHICLE} \
            or t.style.name == "village" and {o.semantic_class for o in objs} >= {ROAD, DEVELOPED, BUILDING, TREE, TERRAIN}
        for o in objs:
            assert name_ok.match(o.name), o.name
            # flat shading: no vertex shared between faces
            assert len(np.unique(o.faces)) == o.faces.size
            tri = o.vertices[o.faces]
            area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            assert (area > 1e-10).all(), o.name


def _normals(o):
    v = o.world_vertices()[o.faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return v, n / np.linalg.norm(n, axis=1, keepdims=True)


def test_faces_outward(towns):
    t = towns["suburb"]
    for o in t.scene.objects:
        v, n = _normals(o)
        if o.semantic_class in (ROAD, TERRAIN):
            assert (n[:, 2] > 0.9).all()
        elif o.semantic_class == DEVELOPED:
            horiz = np.abs(n[:, 2]) > 1e-6
            assert (n[horiz, 2] > 0.9).all()
            c = v[~horiz].mean(axis=1)                  # curbs face out of the developed area
            probe = c[:, :2] + 0.02 * n[~horiz, :2]
            assert shapely.contains_xy(t.developed_area, probe[:, 0], probe[:, 1]).mean() < 0.01
        elif o.semantic_class in (TREE, VEHICLE):
            # closed-ish convex parts: signed volume of each object positive
            vol = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6
            assert vol > 0, o.name
    for o, b in zip([o for o in t.scene.objects if o.semantic_class == BUILDING], t.buildings):
        v, n = _normals(o)
        c = v.mean(axis=1)
        wall = np.abs(n[:, 2]) < 1e-6
        probe = c[wall, :2] + 0.05 * n[wall, :2]
        assert not shapely.contains_xy(b.footprint, probe[:, 0], probe[:, 1]).any()
        assert (n[~wall, 2] > 0).all()


def test_surfaces_layered_on_terrain(towns):
    for t in towns.values():
        by = {o.name: o for o in t.scene.objects}
        assert t.road_area.intersection(t.developed_area).area < 1e-3
        for name, dz in (("road", ROAD_DZ), ("developed", DEVELOPED_DZ)):
            o = by[name]
            v, n = _normals(o)
            flat = n[:, 2] > 0.9
            p = v[flat].reshape(-1, 3)
            np.testing.assert_allclose(p[:, 2] - t.terrain.height(p[:, 0], p[:, 1]), dz, atol=1e-6)
            c = v[flat].mean(axis=1)
            # ground_height agrees with the surface everywhere but in grid-snapping slivers
            # (< 0.1 mm wide) along curved road edges
            bad = np.abs(t.ground_height(c[:, 0], c[:, 1]) - c[:, 2]) > 1e-6
            ar = np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)[flat]
            assert ar[bad].sum() < 1e-3, (name, ar[bad].sum())
        tv = by["terrain"].vertices
        np.testing.assert_allclose(t.terrain.height(tv[:, 0], tv[:, 1]), tv[:, 2], atol=1e-9)
        assert np.abs(tv[:, 2]).max() <= t.config.terrain_relief_m * 2 + 1e-9


def test_layout_json_and_free_space(towns):
    t = towns["downtown"]
    lay = json.loads(json.dumps(t.layout))
    for key in ("roads", "buildings", "trees", "vehicles", "vehicle_slots", "style", "bounds"):
        assert key in lay
    assert len(lay["buildings"]) == len(t.buildings) and lay["style"] == "downtown"
    assert {"nodes", "edges", "lanes"} <= set(lay["roads"])
    free = t.free_space("road", clearance=0.5)
    assert free.area > 0.8 * t.road_area.area
    bu = shapely.union_all([b.footprint for b in t.buildings])
    walk = t.free_space("sidewalk", 0.5)
    assert walk.intersection(bu).area < 1e-9 and walk.area > 0
    with pytest.raises(ValueError):
        t.free_space("river")
    pts = t.sample_points("sidewalk", np.random.default_rng(0), 50)
    assert pts.shape == (50, 2)
    assert np.array_equal(pts, t.sample_points("sidewalk", np.random.default_rng(0), 50))
    assert not shapely.contains_xy(bu.buffer(0.4), pts[:, 0], pts[:, 1]).any()
    assert shapely.contains_xy(t.sidewalk_area, pts[:, 0], pts[:, 1]).all()


def test_routes_follow_lanes(towns):
    t = towns["suburb"]
    a = t.random_route(np.random.default_rng(3), 150.0, 2.0)
    b = t.random_route(np.random.default_rng(3), 150.0, 2.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    pts, yaw = a
    assert len(pts) >= 10 and pts.shape[1] == 2 and yaw.shape == (len(pts),)
    assert shapely.contains_xy(t.road_area.buffer(0.01), pts[:, 0], pts[:, 1]).mean() > 0.97


def test_small_town_triangle_budget():
    # build time is measured by benchmarks/render.py and benchmarks/generate.py, not here
    town = build_town(TownConfig(style="suburb", size_m=150), 1)
    assert 3000 < town.scene.triangle_count() < 60000


def test_vehicles_covering_matches_each_footprint(towns):
    """`Town.vehicles_covering` (the distance pre-test, then the polygon) answers as the
    footprint polygon itself, also at points just inside and outside a grown footprint."""
    from simworld.town.build import draw_transients
    rng = np.random.default_rng(4)
    checked = 0
    for town in towns.values():
        drawn = draw_transients(town, rng, 0.5)
        for o in drawn[:15]:
            for _ in range(15):
                x, y = o.T_world_obj[:2, 3] + rng.uniform(-3.5, 3.5, 2)
                got = town.vehicles_covering(drawn, x, y, margin=0.5)
                want = [bool(shapely.contains_xy(town.vehicle_footprint(d, 0.5), x, y))
                        for d in drawn]
                assert got == want
                checked += sum(want)
    assert checked > 20   # the points do fall inside footprints
