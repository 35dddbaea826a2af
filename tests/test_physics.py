"""Vehicles settled with MuJoCo: resting, upright, clear of everything; re-drawn transients."""

import copy

import mujoco
import numpy as np
import pytest
import shapely

from simworld.classes import VEHICLE
from simworld.town import TownConfig, build_town, differing_transients, draw_transients
from simworld.town.build import ground_height_fn
from simworld.town.physics import settle
from simworld.town.vehicles import CAR_MODELS, footprint


@pytest.fixture(scope="module")
def town():
    return build_town(TownConfig(style="downtown", size_m=150, parking_density=0.5, lane_density=0.4), 11)


def _wheel_gaps(town, slot):
    m = CAR_MODELS[slot.model]
    T = slot.T_world_obj
    gaps = []
    for lo, hi in m.boxes()[2:]:
        c = np.array([[x, y, 0.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
        w = c @ T[:3, :3].T + T[:3, 3]
        gaps.append(w[:, 2] - town.ground_height(w[:, 0], w[:, 1]))
    return np.array(gaps)      # (4 wheels, 4 corners)


def test_every_vehicle_rests_upright(town):
    assert len(town.vehicle_pool) >= 10 and all(s.settled for s in town.vehicle_pool)
    assert {s.kind for s in town.vehicle_pool} == {"parking", "lane"}
    for s in town.vehicle_pool:
        g = _wheel_gaps(town, s)
        assert g.min() > -0.003, (s.name, g.min())              # no sinking into the ground
        # a rigid car on the creased (piecewise-planar) ground stands on at least three wheels;
        # the fourth may hang a few mm above a crease
        touch = g.min(axis=1)
        assert (touch < 0.003).sum() >= 3 and touch.max() < 0.012, (s.name, g)
        assert s.T_world_obj[2, 2] > 0.99                       # upright
        assert np.hypot(s.T_world_obj[0, 3] - s.x, s.T_world_obj[1, 3] - s.y) < 0.05
        # every vertex above the ground beneath it (bodies and cabins included)
        o = next(o for o in [*town.scene.objects, *draw_transients(town, np.random.default_rng(0), 0.0)]
                 if o.name == s.name) if s.slot_id in town.satellite_vehicles else None
        if o is not None:
            w = o.world_vertices()
            assert (w[:, 2] - town.ground_height(w[:, 0], w[:, 1]) > -0.003).all()


def test_pool_clear_of_buildings_trees_and_each_other(town):
    fps = [footprint(s.T_world_obj[0, 3], s.T_world_obj[1, 3],
                     np.arctan2(s.T_world_obj[1, 0], s.T_world_obj[0, 0]), CAR_MODELS[s.model])
           for s in town.vehicle_pool]
    bu = shapely.union_all([b.footprint for b in town.buildings])
    trunks = shapely.union_all([shapely.Point(t.x, t.y).buffer(t.trunk_r) for t in town.trees])
    for i, f in enumerate(fps):
        assert not f.intersects(bu) and not f.intersects(trunks)
        for g in fps[i + 1:]:
            assert not f.intersects(g)


def test_mjcf_is_the_settled_model(town):
    m = mujoco.MjModel.from_xml_string(town.mjcf)
    assert m.nbody == len(town.vehicle_pool) + 1 and m.nhfield == len(town.vehicle_pool)
    assert m.opt.timestep == pytest.approx(0.004)
    assert not m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP   # sleep: settling only
    # it starts at the settled state (MJCF prints 6 significant digits)
    q = m.qpos0.reshape(-1, 7)
    P = np.array([s.T_world_obj[:3, 3] for s in town.vehicle_pool])
    np.testing.assert_allclose(q[:, :3], P, atol=1e-3)


def test_sleeping_cars_settle_where_awake_ones_do(town):
    """Settling lets resting cars sleep (MuJoCo skips them): the poses match an always-awake
    simulation of the same drop to well under a millimetre and a hundredth of a degree."""
    slots = copy.deepcopy(town.vehicle_pool)
    ground = ground_height_fn(town.terrain, town.road_area, town.developed_area)   # build_town's
    poses = {}
    for sleep in (True, False):
        settle(slots, ground, town.buildings, sleep=sleep)
        assert all(s.settled for s in slots)
        poses[sleep] = np.stack([s.T_world_obj for s in slots])
    np.testing.assert_array_equal(poses[True], np.stack([s.T_world_obj for s in town.vehicle_pool]))
    d = np.linalg.norm(poses[True][:, :3, 3] - poses[False][:, :3, 3], axis=1)
    R = np.einsum("nji,njk->nik", poses[True][:, :3, :3], poses[False][:, :3, :3])
    ang = np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert d.max() < 5e-4 and ang.max() < 0.01, (d.max(), ang.max())


def test_satellite_vehicles_in_scene(town):
    veh = [o for o in town.scene.objects if o.semantic_class == VEHICLE]
    assert len(veh) == len(town.satellite_vehicles) > 0
    by = {s.name: s for s in town.vehicle_pool}
    for o in veh:
        assert o.instance_id == by[o.name].instance_id
        np.testing.assert_array_equal(o.T_world_obj, by[o.name].T_world_obj)


def test_draw_transients_deterministic_and_stable_ids(town):
    sat = {o.instance_id: o for o in town.scene.transient_objects}
    pool_ids = {s.instance_id: s for s in town.vehicle_pool}
    static_ids = {o.instance_id for o in town.scene.static_objects}
    a = draw_transients(town, np.random.default_rng(5), 0.5)
    b = draw_transients(town, np.random.default_rng(5), 0.5)
    assert [(o.instance_id, o.T_world_obj.tobytes()) for o in a] == \
           [(o.instance_id, o.T_world_obj.tobytes()) for o in b]
    ids = [o.instance_id for o in a]
    assert len(set(ids)) == len(ids) and not set(ids) & static_ids
    moved = kept = new = 0
    for o in a:
        ident = pool_ids[o.instance_id]
        assert o.name == ident.name and o.rgb == ident.rgb       # identity keeps looks and id
        if o.instance_id in sat:
            same = np.array_equal(o.T_world_obj, sat[o.instance_id].T_world_obj)
            kept += same
            moved += not same
            assert np.array_equal(o.vertices, sat[o.instance_id].vertices)
        else:
            new += 1
    assert moved > 0 and kept > 0 and new > 0
    # the ground capture's vehicles never overlap each other
    fps = [footprint(o.T_world_obj[0, 3], o.T_world_obj[1, 3],
                     np.arctan2(o.T_world_obj[1, 0], o.T_world_obj[0, 0]),
                     CAR_MODELS[pool_ids[o.instance_id].model]) for o in a]
    for i in range(len(fps)):
        for j in range(i + 1, len(fps)):
            assert not fps[i].intersects(fps[j])
    same = draw_transients(town, np.random.default_rng(1), 0.0)
    assert [(o.instance_id, o.T_world_obj.tobytes()) for o in same] == \
           sorted((i, o.T_world_obj.tobytes()) for i, o in sat.items())
    allnew = draw_transients(town, np.random.default_rng(2), 1.0)
    for o in allnew:
        if o.instance_id in sat:
            assert not np.array_equal(o.T_world_obj, sat[o.instance_id].T_world_obj)
    diff = differing_transients(town, a)
    assert len(diff) == moved + new
    scene2 = town.scene.with_transients(a)
    assert len(scene2.transient_objects) == len(a)
