"""TownConfig.palette_jitter: per-town colours around the style's; nothing else moves."""

from __future__ import annotations

import numpy as np
import pytest

from simworld.assets import shipped
from simworld.town.build import build_town, town_id_of
from simworld.town.config import TownConfig
from simworld.town.palette import jittered_palette


def _town(**kw):
    return build_town(TownConfig(style="suburb", size_m=100, physics=False, **kw), 5)


def test_unset_jitter_keeps_the_town_id_and_dump():
    cfg = TownConfig(style="suburb", size_m=100)
    assert "palette_jitter" not in cfg.model_dump(mode="json")
    assert town_id_of(cfg, 5) != town_id_of(cfg.model_copy(update={"palette_jitter": 0.3}), 5)


def test_jitter_changes_colours_within_the_gain_and_nothing_else():
    a, b = _town(), _town(palette_jitter=0.3)
    oa, ob = ({o.name: o for o in t.scene.objects} for t in (a, b))
    assert oa.keys() == ob.keys()
    for n in oa:   # same geometry, ids and classes
        assert np.array_equal(oa[n].vertices, ob[n].vertices), n
        assert (oa[n].semantic_class, oa[n].instance_id) == (ob[n].semantic_class, ob[n].instance_id)
    moved = 0
    for n in oa:
        ca, cb = np.asarray(oa[n].rgb), np.asarray(ob[n].rgb)
        if n.startswith("vehicle"):
            assert np.array_equal(ca, cb)       # car colours are not the style's
            continue
        gain = cb[ca > 0.05] / ca[ca > 0.05]
        assert np.all(gain >= 0.7 - 1e-9) and np.all((gain <= 1.3 + 1e-9) | (cb[ca > 0.05] == 1.0))
        moved += not np.array_equal(ca, cb)
    assert moved > len(oa) // 2
    assert [s.T_world_obj.tolist() for s in a.vehicle_pool] == [
        s.T_world_obj.tolist() for s in b.vehicle_pool]
    assert a.satellite_vehicles == b.satellite_vehicles
    again = _town(palette_jitter=0.3)
    assert [o.rgb for o in again.scene.objects] == [o.rgb for o in b.scene.objects]
    assert all(np.array_equal(again.scene.textures[k], b.scene.textures[k]) for k in b.scene.textures)


def test_jitter_draws_differ_per_town_seed():
    assets = shipped()
    s1, _ = jittered_palette(assets.styles["suburb"], assets.trees, 0.3, 1)
    s2, _ = jittered_palette(assets.styles["suburb"], assets.trees, 0.3, 2)
    assert s1.roof_palette != s2.roof_palette and s1.road_rgb != s2.road_rgb


def test_jitter_out_of_range_is_refused():
    with pytest.raises(Exception, match="palette_jitter"):
        TownConfig(palette_jitter=0.9)
