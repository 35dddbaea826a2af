"""pytest plugin (entry point `pytest11: simworld`): seeded towns and ground/satellite pairs
with known offsets as fixtures, so a localizer's unit test reads

    def test_my_localizer(simworld_pairs):
        for pair in simworld_pairs(n=10, max_offset_m=8.0, seed=0):
            dx, dy = my_localizer(pair.ground, pair.satellite)      # (east, north) metres
            assert math.hypot(dx - pair.offset_m[0], dy - pair.offset_m[1]) < 1.0

Fixtures: `simworld_town` (session-wide; the scenario and seed come from the ini options
`simworld_scenario`, default 'tiny', and `simworld_seed`, default 0) and `simworld_pairs`, a
factory of `simworld.api.Pair`s. Everything is deterministic: the same seed gives bit-identical
pairs in every run and process. Nothing is imported until a fixture is used.
"""

from __future__ import annotations

import numpy as np
import pytest

from simworld.api import load_town


def pytest_addoption(parser):
    parser.addini("simworld_scenario", "scenario name or YAML path of the simworld_town "
                  "fixture", default="tiny")
    parser.addini("simworld_seed", "town seed of the simworld_town fixture", default="0")


@pytest.fixture(scope="session")
def simworld_town(pytestconfig):
    """A `simworld.api.Town`, built once per session (and cached per process)."""
    return load_town(pytestconfig.getini("simworld_scenario"),
                     seed=int(pytestconfig.getini("simworld_seed")))


@pytest.fixture
def simworld_pairs(simworld_town):
    """A factory: simworld_pairs(n=10, max_offset_m=5.0, seed=0, offsets=None, **pair_kw)
    -> n Pairs at random valid poses, each tile centred so that the true position lies
    `offset_m` (east, north) from its centre; offsets are uniform in +-max_offset_m unless
    given. pair_kw go to `Town.pair` (camera, sat_size, mpp, appearance_seed)."""

    def make(n: int = 10, max_offset_m: float = 5.0, seed: int = 0, offsets=None, **pair_kw):
        poses = simworld_town.random_poses(n, seed=seed)
        if offsets is None:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0FF5]))
            offsets = rng.uniform(-max_offset_m, max_offset_m, size=(n, 2))
        return [simworld_town.pair(p, tuple(map(float, o)), **pair_kw)
                for p, o in zip(poses, offsets)]
    return make
