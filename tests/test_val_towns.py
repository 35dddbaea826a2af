"""Held-out validation towns (`towns.val_area`): val comes from those towns alone, and every
other split keeps exactly the samples it has without them."""

from __future__ import annotations

from pathlib import Path

import pytest
import shapely

from simworld.config import ConfigError
from simworld.jobs import build_towns
from simworld.sampling import (TownPlanner, camera_regions, check_tiles_fit, plan_scenario,
                               split_regions, town_slots)
from simworld.scenario import Scenario, TownEntry, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _with_val_town(s: Scenario, entry: TownEntry) -> Scenario:
    return Scenario.model_validate({**s.model_dump(), "towns": {
        **s.towns.model_dump(), "val_area": [entry.model_dump()]}})


def test_a_scenario_without_them_resolves_as_before():
    """No val_area key in the resolved scenario (dataset.json), so no fingerprint moves."""
    s = load_scenario(ROOT / "scenarios/tiny.yaml")
    assert "val_area" not in s.resolved()["towns"]
    v = _with_val_town(s, TownEntry(style="downtown", size_m=120))
    assert v.resolved()["towns"]["val_area"][0]["style"] == "downtown"
    slots = town_slots(v)
    assert [t.area for t in slots] == ["same", "cross", "val"]
    assert [t.seed for t in slots[:2]] == [t.seed for t in town_slots(s)]   # the others keep theirs


def test_val_comes_from_the_validation_towns_alone():
    s = load_scenario(ROOT / "scenarios/tiny.yaml")
    s = s.model_copy(update={"splits": s.splits.model_copy(
        update={"train": 60, "val": 20, "test_same": 20, "test_cross": 20})})
    v = _with_val_town(s, TownEntry(style="downtown", size_m=120))
    towns = build_towns(v, progress=False)
    plans = plan_scenario(v, towns)
    before = plan_scenario(s, towns[:2])
    val_town = next(t.index for t in town_slots(v) if t.area == "val")
    assert len(plans["val"]) == 20 and {p.town for p in plans["val"]} == {val_town}
    for split in ("train", "test_same", "test_cross"):   # the same samples, field for field
        assert plans[split] == before[split], split
    # the same-area town keeps its cells; its val cells hold no split now
    regions = camera_regions(v, towns)[0]
    assert "val" not in regions
    cells = split_regions(towns[0], s, 0, regions["free"])
    assert regions["train"].symmetric_difference(
        regions["free"].intersection(cells["train"])).area < 1e-6
    # town by town, in any order, the planner gives the same plans
    planner = TownPlanner(v)
    for i in reversed(range(len(towns))):
        planner.add(i, towns[i])
    assert planner.plans() == plans


def test_drives_fill_val_in_the_validation_towns():
    """kitti-like drives: val frames stand in the validation town; train and test_same are
    the frames they are without it."""
    s = load_scenario(ROOT / "scenarios/kitti-like.yaml")
    small = s.towns.same_area[0].model_copy(update={"size_m": 240.0})
    s = s.model_copy(update={
        "towns": s.towns.model_copy(update={
            "same_area": [small],
            "cross_area": [s.towns.cross_area[0].model_copy(update={"size_m": 220.0})]}),
        "splits": s.splits.model_copy(update={"train": 100, "val": 20, "test_same": 20,
                                              "test_cross": 20}),
        "ground": s.ground.model_copy(update={"frames_per_sequence": 60}),
        "satellite": s.satellite.model_copy(update={"center_jitter_m": 2.0})})
    v = _with_val_town(s, TownEntry(**{**small.model_dump(), "style": "downtown"}))
    towns = build_towns(v, progress=False)
    plans = plan_scenario(v, towns)
    before = plan_scenario(s, towns[:2])
    assert len(plans["val"]) == 20 and {p.town for p in plans["val"]} == {2}
    assert all(p.sequence["id"].startswith(towns[2].town_id) for p in plans["val"])
    for split in ("train", "test_same", "test_cross"):
        assert plans[split] == before[split], split
    cells = split_regions(towns[0], s, 0)
    for p in plans["train"] + plans["test_same"]:
        assert not shapely.contains_xy(cells["val"], *p.pose[:2]), p.sample_id


def test_bad_validation_towns_are_refused_up_front(tmp_path):
    text = (ROOT / "scenarios/tiny.yaml").read_text()
    bad = tmp_path / "s.yaml"
    bad.write_text(text.replace("splits: {train: 6, val: 2,", "splits: {train: 6, val: 0,")
                   .replace("  cross_area:", "  val_area:\n    - {style: suburb, size_m: 120}\n"
                            "  cross_area:"))
    with pytest.raises(ConfigError, match="val_area.*splits.val"):
        load_scenario(bad)
    small = tmp_path / "t.yaml"
    small.write_text(text.replace("  cross_area:", "  val_area:\n    - {style: suburb, size_m: 60}\n"
                                  "  cross_area:"))
    s = load_scenario(small)
    s = s.model_copy(update={"satellite": s.satellite.model_copy(update={"inside_town": True})})
    with pytest.raises(ConfigError, match=r"towns\.val_area\.0\.size_m"):
        check_tiles_fit(s)
