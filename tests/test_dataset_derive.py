"""Experiment-time derivations: noisy initial poses and the simulated monocular depth prior."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simworld.config import ConfigError, validate
from simworld.dataset.streams import sample_key
from simworld.dataset.synthetic import make_sample
from simworld.geometry import angle_error_deg

from cross.data.derive import (
    ORIENTATION_NOISE_DEG, MonoPriorConfig, NoiseSetting, boundary_mask, initial_pose, mono_prior,
    mono_prior_params,
)


def test_sample_key_is_stable():
    # sha256-based, not Python's salted hash(): the same in every process and run
    assert sample_key("town0_000012") == sample_key("town0_000012")
    assert sample_key("a") == int.from_bytes(
        bytes.fromhex("ca978112ca1bbdcafac231b39a23dc4da786eff8147c4e72b9807785afee48bb")[:8], "big") >> 1


def test_initial_pose_deterministic_in_range_and_nested():
    pose = (12.0, -3.0, math.radians(170.0))
    ids = [f"s{i}" for i in range(300)]
    for O in ORIENTATION_NOISE_DEG:
        noise = NoiseSetting(translation_m=20.0, orientation_deg=O)
        p = np.array([initial_pose(5, s, pose, noise) for s in ids])
        assert np.array_equal(p, np.array([initial_pose(5, s, pose, noise) for s in ids]))
        assert np.all(np.abs(p[:, 0] - 12.0) <= 20.0) and np.all(np.abs(p[:, 1] + 3.0) <= 20.0)
        assert np.all((p[:, 2] > -math.pi) & (p[:, 2] <= math.pi))
        err = angle_error_deg(np.degrees(p[:, 2]), 170.0)
        assert np.all(err <= O + 1e-9)
        if O:
            assert err.max() > 0.8 * O  # uses the range (uniform), not a narrow part of it
    # noise levels are nested: half the box, half the offset
    a = initial_pose(5, "s1", pose, NoiseSetting(translation_m=10.0))
    b = initial_pose(5, "s1", pose, NoiseSetting(translation_m=20.0))
    np.testing.assert_allclose(b[:2] - pose[:2], 2 * (a[:2] - np.array(pose[:2])))
    assert initial_pose(5, "s1", pose, NoiseSetting(translation_m=0.0))[:2].tolist() == [12.0, -3.0]
    assert not np.array_equal(initial_pose(6, "s1", pose, NoiseSetting()),
                              initial_pose(5, "s1", pose, NoiseSetting()))
    assert not np.array_equal(initial_pose(5, "s2", pose, NoiseSetting()),
                              initial_pose(5, "s1", pose, NoiseSetting()))
    with pytest.raises(ConfigError):
        validate(NoiseSetting, {"translation_m": 5, "orientation_deg": 200}, "noise")


def test_mono_prior_scale_monotone_and_invalid_zero():
    s = make_sample("m1", width=96, height=64)
    depth, inst = s.ground_depth, s.ground_instance
    clean = MonoPriorConfig(boundary_blur_px=0.0, noise_std=0.0)
    prior = mono_prior(depth, inst, 3, "m1", clean)
    valid = depth > 0
    assert np.array_equal(prior > 0, valid)  # depth 0 stays 0 and nothing else becomes 0
    scale, gamma, _ = mono_prior_params(3, "m1", clean)
    assert abs(math.log(scale)) > 1e-3 and 0.3 <= scale <= 3.0 and 0.9 <= gamma <= 1.1
    order = np.argsort(depth[valid], kind="stable")
    d, p = depth[valid][order], prior[valid][order]
    assert np.all(np.diff(p)[np.diff(d) > 0] > 0)  # strictly monotone in the true depth
    ratio = p / d
    assert not np.allclose(ratio, 1.0, rtol=1e-3)  # not metric
    # deterministic per (seed, sample id), different across seeds
    full = MonoPriorConfig()
    assert np.array_equal(mono_prior(depth, inst, 3, "m1", full), mono_prior(depth, inst, 3, "m1", full))
    assert not np.array_equal(mono_prior(depth, inst, 4, "m1", full), mono_prior(depth, inst, 3, "m1", full))


def test_mono_prior_blur_only_near_boundaries():
    depth = np.full((32, 32), 10.0, np.float32)
    depth[:, 16:] = 30.0
    depth[:4] = 0.0  # sky
    inst = np.zeros((32, 32), np.uint16)
    inst[:, 16:] = 7
    cfg = MonoPriorConfig(noise_std=0.0, boundary_width_px=2, boundary_blur_px=2.0,
                          scale_min=1.0, scale_max=1.0, gamma_min=1.0, gamma_max=1.0)
    prior = mono_prior(depth, inst, 0, "b", cfg)
    edge = boundary_mask(inst, depth > 0, 2)
    np.testing.assert_allclose(prior[~edge], depth[~edge])
    mid = prior[20, 14:18]
    assert 10.0 < mid[1] < 30.0 and 10.0 < mid[2] < 30.0  # soft edge between the surfaces
    assert np.all(prior[:4] == 0)


def test_mono_config_is_strict():
    with pytest.raises(ConfigError, match="scale_min must be <= scale_max"):
        validate(MonoPriorConfig, {"scale_min": 2.0, "scale_max": 1.0}, "prior")
    with pytest.raises(ConfigError, match="unknown key"):
        validate(MonoPriorConfig, {"blur": 1}, "prior")


def test_mono_prior_puts_the_sky_at_its_far_plane_when_asked():
    depth = np.full((16, 16), 10.0, np.float32)
    depth[:4] = 0.0  # sky
    inst = np.zeros((16, 16), np.uint16)
    cfg = MonoPriorConfig(noise_std=0.0, boundary_blur_px=0.0, scale_min=2.0, scale_max=2.0,
                          gamma_min=1.0, gamma_max=1.0, sky_depth_m=100.0)
    prior = mono_prior(depth, inst, 0, "sky", cfg)
    np.testing.assert_allclose(prior[:4], 200.0)      # the same unknown scale as the rest
    np.testing.assert_allclose(prior[4:], 20.0)
    assert np.all(mono_prior(depth, inst, 0, "sky", cfg.model_copy(update={"sky_depth_m": None}))[:4] == 0)
