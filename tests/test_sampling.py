"""Pose sampling on real towns: free space, split disjointness, tiles, --limit selection."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from simworld.geometry import in_central_quarter
from simworld.jobs import build_towns
from simworld.sampling import (TownPlanner, camera_regions, limit_plan, plan_scenario,
                               position_pixel, town_slots)
from simworld.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_many():
    """tiny.yaml's towns with many more samples per split (planning only, no rendering)."""
    s = load_scenario(ROOT / "scenarios/tiny.yaml")
    s = s.model_copy(update={"splits": s.splits.model_copy(
        update={"train": 150, "val": 40, "test_same": 40, "test_cross": 60})})
    towns = build_towns(s, progress=False)
    return s, towns, plan_scenario(s, towns)


def test_poses_outside_buildings_trees_and_on_streets(tiny_many):
    s, towns, plans = tiny_many
    for split, ps in plans.items():
        for p in ps:
            town = towns[p.town]
            x, y, z, yaw = p.pose
            assert not shapely.contains_xy(town.obstacles(0.3), x, y), (p.sample_id, "obstacle")
            street = shapely.union(town.road_area, town.sidewalk_area)
            assert shapely.contains_xy(street, x, y), (p.sample_id, "not on a road or sidewalk")
            for t in town.trees:  # never inside a crown at camera height
                inside_xy = np.hypot(x - t.x, y - t.y) < t.crown_r
                inside_z = t.z + t.trunk_h <= z <= t.z + t.trunk_h + t.crown_h
                assert not (inside_xy and inside_z), p.sample_id
            ground = float(town.ground_height(np.array([x]), np.array([y]))[0])
            assert z == pytest.approx(ground + s.ground.height_m)


def test_same_area_splits_are_disjoint_places(tiny_many):
    s, towns, plans = tiny_many
    regions = camera_regions(s, towns)[0]
    for a in ("train", "val", "test_same"):
        for b in ("train", "val", "test_same"):
            if a < b:
                assert regions[a].intersection(regions[b]).area < 1e-6
    for split in ("train", "val", "test_same"):
        for p in plans[split]:
            assert p.town == 0 and shapely.contains_xy(regions[split], *p.pose[:2])
    cross = {i.index for i in town_slots(s) if i.area == "cross"}
    assert {p.town for p in plans["test_cross"]} == cross


def test_central_quarter_uniform(tiny_many):
    s, towns, plans = tiny_many
    uv = np.array([position_pixel(p, s.satellite.size) for ps in plans.values() for p in ps])
    assert in_central_quarter(uv, s.satellite.size).all()
    # uniform over the quarter: each half of it holds a fair share
    off = uv - s.satellite.size / 2
    assert 0.3 < np.mean(off[:, 0] > 0) < 0.7 and 0.3 < np.mean(off[:, 1] > 0) < 0.7


def test_limit_takes_each_splits_first_samples(tiny_many):
    _, _, plans = tiny_many
    for n in (1, 4, 7, 50):
        lim = limit_plan(plans, n)
        assert sum(len(v) for v in lim.values()) == n
        if n >= 4:
            assert all(len(v) >= 1 for v in lim.values())
        for split, ps in lim.items():
            assert [p.sample_id for p in ps] == [p.sample_id for p in plans[split][:len(ps)]]


def test_planning_a_limit_plans_the_limits_samples_exactly(tiny_many):
    """`plan_scenario(..., limit)` plans only the kept samples (what `generate --limit` does),
    and they are the full plan's, field for field."""
    s, towns, plans = tiny_many
    for n in (1, 5, 33, 10_000):
        assert plan_scenario(s, towns, n) == limit_plan(plans, n), n


def test_town_planner_plans_each_town_as_it_arrives(tiny_many):
    """`simworld generate` plans town by town as a pool builds them, in any order: each town
    brings its own independent poses, and together they are `plan_scenario`'s plans."""
    s, towns, plans = tiny_many
    for limit in (None, 33):
        planner = TownPlanner(s, limit)
        for i in reversed(range(len(towns))):
            new = planner.add(i, towns[i])
            assert new and {p.town for p in new} == {i}
        assert planner.plans() == limit_plan(plans, limit)


def test_trajectory_frames_about_a_metre_apart():
    """kitti-like sampling on a small town: consecutive frames of a sequence ~1 m apart,
    yaw along the drive, turns included."""
    s = load_scenario(ROOT / "scenarios/kitti-like.yaml")
    s = s.model_copy(update={
        "towns": s.towns.model_copy(update={
            "same_area": [s.towns.same_area[0].model_copy(update={"size_m": 240.0})],
            "cross_area": [s.towns.cross_area[0].model_copy(update={"size_m": 220.0})]}),
        "splits": s.splits.model_copy(update={"train": 120, "val": 20, "test_same": 20,
                                              "test_cross": 30}),
        "ground": s.ground.model_copy(update={"frames_per_sequence": 80}),
        # towns this small leave no room for the scenario's +-20 m tile offset
        "satellite": s.satellite.model_copy(update={"center_jitter_m": 2.0})})
    towns = build_towns(s, progress=False)
    plans = plan_scenario(s, towns)
    # drives fill an area's splits round-robin over its towns: planned once the area is in
    planner = TownPlanner(s, 50)
    cross = planner.add(1, towns[1])
    assert cross and {p.split for p in cross} == {"test_cross"}
    assert {p.split for p in planner.add(0, towns[0])} == {"train", "val", "test_same"}
    assert planner.plans() == limit_plan(plans, 50)
    seqs: dict[str, list] = {}
    for ps in plans.values():
        for p in ps:
            assert p.sequence is not None
            seqs.setdefault(p.sequence["id"], []).append(p)
    steps, turns = [], 0.0
    for ps in seqs.values():
        ps.sort(key=lambda p: p.sequence["index"])
        for a, b in zip(ps, ps[1:]):
            if b.sequence["index"] == a.sequence["index"] + 1:
                steps.append(np.hypot(b.pose[0] - a.pose[0], b.pose[1] - a.pose[1]))
                turns = max(turns, abs((b.pose[3] - a.pose[3] + np.pi) % (2 * np.pi) - np.pi))
    steps = np.array(steps)
    assert len(steps) > 50 and np.median(steps) == pytest.approx(1.0, abs=0.05)
    assert turns > np.radians(5)  # drives turn at intersections
