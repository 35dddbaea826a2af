"""cross/analysis/depth.py: SPEC depth metrics by hand, median alignment, the run end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cross.analysis import depth as D


def test_depth_metrics_by_hand_with_out_of_range_pixels_left_out():
    true = np.array([[2.0, 4.0, 0.0],
                     [10.0, 150.0, 0.5]])          # 0, 150 m and 0.5 m are not evaluated
    pred = np.array([[2.2, 7.0, 7.0],
                     [7.0, 1.0, 9.0]])
    m = D.depth_metrics(pred, true)
    # valid: (2.2 vs 2), (7 vs 4), (7 vs 10): rel errors 0.1, 0.75, 0.3; ratios 1.1, 1.75, 1.4286
    assert m["n"] == 3.0
    assert m["abs_rel"] == pytest.approx((0.1 + 0.75 + 0.3) / 3)
    assert m["delta1"] == pytest.approx(1 / 3)          # only 1.1 < 1.25
    assert m["delta2"] == pytest.approx(2 / 3)          # 1.1, 1.4286 < 1.5625
    assert m["delta3"] == pytest.approx(1.0)            # all < 1.953


def test_depth_metrics_delta2_boundary_and_nonpositive_prediction():
    true = np.array([[1.0, 100.0]])
    pred = np.array([[1.25 ** 2, 0.0]])   # exactly 1.25^2: not strictly below -> fails delta2
    m = D.depth_metrics(pred, true)
    assert m["n"] == 2.0
    assert m["delta2"] == 0.0 and m["delta3"] == 0.5
    assert m["abs_rel"] == pytest.approx((0.5625 + 1.0) / 2)


def test_pooling_weights_images_by_their_pixel_count():
    a = D.depth_metrics(np.array([[2.0]]), np.array([[1.0]]))            # abs_rel 1, 1 px
    b = D.depth_metrics(np.full((1, 3), 5.0), np.full((1, 3), 5.0))      # abs_rel 0, 3 px
    pooled = D.pool_depth_metrics([a, b])
    both = D.depth_metrics(np.array([[2.0, 5, 5, 5]]), np.array([[1.0, 5, 5, 5]]))
    assert pooled == pytest.approx(both)
    assert pooled["abs_rel"] == pytest.approx(0.25)


def test_median_alignment_makes_a_scaled_copy_exact():
    rng = np.random.default_rng(0)
    true = rng.uniform(1.0, 90.0, size=(6, 8))
    true[0, :3] = 0.0                         # no depth there: ignored by the alignment
    prior = true * 0.37
    aligned = D.median_align(prior, true)
    assert D.median_scale(prior, true) == pytest.approx(1 / 0.37)
    m = D.depth_metrics(aligned, true)
    assert m["abs_rel"] == pytest.approx(0.0, abs=1e-12)
    assert m["delta1"] == 1.0


def test_run_end_to_end(tiny_run, tiny_dataset, tmp_path):
    out = D.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path / "depth")
    json.dumps(out)
    assert set(out["rows"]) == {"model", "model_median_scaled", "mono_prior_metric",
                                "mono_prior"}
    for row in out["rows"].values():
        assert set(row) == {"abs_rel", "delta1", "delta2", "delta3"}
        assert row["abs_rel"] >= 0
        assert 0 <= row["delta1"] <= row["delta2"] <= row["delta3"] <= 1
    # the simulated prior is the truth up to scale, gamma in [0.9, 1.1], soft edges and 3 %
    # noise: median-aligned it must be far better than a 12-step model
    prior = out["rows"]["mono_prior"]
    assert prior["abs_rel"] < 0.3 and prior["delta1"] > 0.6
    assert out["figures"] == ["depth_maps.png"]
    assert (tmp_path / "depth" / "depth_maps.png").stat().st_size > 1000
    assert "median" in out["notes"]


def test_rows_match_a_recomputation_from_the_features(tiny_run, tiny_dataset, tmp_path):
    """"model" is the prediction as it is; "mono_prior_metric" the prior as training derives
    it (the run's config and seed); "mono_prior" that prior median-aligned per image."""
    from cross.analysis.features import iter_pairs, run_sources
    from cross.data.derive import MonoPriorConfig
    cfg, dev, sources = run_sources(tiny_run, with_backbone=False, with_untrained=False)
    pairs = list(iter_pairs(cfg, tiny_dataset, "test_same", sources, dev, run_dir=tiny_run))
    prior = [D.mono_prior_of(p, cfg.seed, cfg.data.mono_prior or MonoPriorConfig())
             for p in pairs]
    out = D.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path)
    for row, maps in (("model", [p.sources["trained"].depth for p in pairs]),
                      ("mono_prior_metric", prior),
                      ("mono_prior", [D.median_align(m, p.ground_depth)
                                      for m, p in zip(prior, pairs)])):
        want = D.pool_depth_metrics([D.depth_metrics(m, p.ground_depth)
                                     for m, p in zip(maps, pairs)])
        want.pop("n")
        assert out["rows"][row] == pytest.approx(want), row


def test_a_prior_off_by_scale_alone_fails_metric_and_passes_median_aligned(tiny_run,
                                                                          tiny_dataset):
    """A prior that is the truth times 2 (no gamma, edges or noise): at its own scale AbsRel
    is exactly 1 and no pixel is within 1.25^3 = 1.95; median-aligned it is exact."""
    from cross.analysis.features import iter_pairs, run_sources
    from cross.data.derive import MonoPriorConfig
    cfg, dev, sources = run_sources(tiny_run, with_backbone=False, with_untrained=False)
    pair = next(iter(iter_pairs(cfg, tiny_dataset, "test_same", sources, dev,
                                run_dir=tiny_run, max_samples=1)))
    doubled = MonoPriorConfig(scale_min=2.0, scale_max=2.0, gamma_min=1.0, gamma_max=1.0,
                              boundary_width_px=0, noise_std=0.0)
    prior = D.mono_prior_of(pair, cfg.seed, doubled)
    metric = D.depth_metrics(prior, pair.ground_depth)
    assert metric["abs_rel"] == pytest.approx(1.0, abs=1e-6)
    assert metric["delta3"] == 0.0
    aligned = D.depth_metrics(D.median_align(prior, pair.ground_depth), pair.ground_depth)
    assert aligned["abs_rel"] == pytest.approx(0.0, abs=1e-6) and aligned["delta1"] == 1.0


def test_saved_analysis_is_reused_only_while_its_inputs_hold(tiny_run, tiny_dataset, tmp_path,
                                                             monkeypatch):
    import shutil

    from cross.analysis import registry
    from cross.train import checkpoint as ckpt
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    calls, real_load = [], registry.load
    monkeypatch.setattr(registry, "load", lambda name: calls.append(name) or real_load(name))

    def analyze():
        return registry.analyze("depth", run, tiny_dataset, "test_same", tmp_path / "an",
                                max_samples=1, skip_existing=True)
    first = analyze()
    assert first["dataset_fingerprint"] == json.loads(
        (tiny_dataset / "dataset.json").read_text())["fingerprint"]
    assert analyze() == first and len(calls) == 1             # same inputs: reused
    # the same weights relabelled with another evaluation setting (as an adopted run is)
    for name in (ckpt.BEST, ckpt.LATEST):
        cfg = json.loads(ckpt.load(run / name)["config"])
        cfg["eval"]["settings"][0]["orientation_noise_deg"] = 10.0
        ckpt.save_with_config(run / name, run / name, json.dumps(cfg))
    redone = analyze()
    assert len(calls) == 2 and redone["eval"]["settings"][0]["orientation_noise_deg"] == 10.0
    # a document saved before these inputs were recorded still counts as matching them
    path = registry.doc_path(tmp_path / "an", "depth", "test_same")
    legacy = {k: v for k, v in redone.items() if k not in ("eval", "dataset_fingerprint")}
    path.write_text(json.dumps(legacy))
    assert analyze() == legacy and len(calls) == 2
    # ... but one of an older version of the analysis (or of none recorded: version 1) is
    # redone: the depth document gained the row mono_prior_metric in version 2
    assert redone["analysis_version"] == registry.VERSIONS["depth"] == 2
    path.write_text(json.dumps({k: v for k, v in legacy.items() if k != "analysis_version"}))
    again = analyze()
    assert len(calls) == 3 and "mono_prior_metric" in again["rows"]
