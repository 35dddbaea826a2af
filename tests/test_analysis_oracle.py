"""Oracle swaps (cross/analysis/oracle.py) on the rendered tiny datasets with the tiny run.

Measured on scenarios/tiny.yaml with the 12-step tiny run (12 samples of all splits, N = 16
nodes of which ~half see sky): with every swap the true pose is within the top 5 % of a
17 x 17 x 32 grid around it on 10 / 12 samples (model alone: 2-3 / 12), and a 21 x 21 x 32
exhaustive search (1 m, 11.25 deg steps) from the initial poses (median 8.6 m off) ends closer
to the truth: 3.1 m (median; model alone 11.5 m) on one run, 6.6 m (model alone 6.9 m) on a run
that differs from it by float rounding only (the 12-step run's weights are chaotic in it, and
which nodes see a static surface decides the oracle's search; untrained models: 1.9-6.7 m).
The ranking is the robust figure; the test asserts the search only beats the initial poses.
The true pose is not the strict maximum: facade nodes land on footprint edges (half roof, half
ground after bilinear sampling), nodes outside the 51 m tile read cosine 0 with the same zero
logit as static ones, the S/8 class map has 6.4 m cells, and only 3-9 static nodes are visible
per sample.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from cross.analysis import oracle
from cross.analysis.oracle import ORACLE_KEYS, ROWS, SWAPS, apply_swaps
from cross.config import SearchConfig
from cross.data.datasets import make_dataset
from cross.data.derive import NoiseSetting
from cross.data.loader import collate
from cross.data.resize import cameras_at
from cross.evaluation.metrics import localization_metrics, pose_errors
from cross.evaluation.predict import eval_dataset, predict
from cross.models.hypotheses import centre_index, grid_hypotheses
from cross.models.inference import localize
from cross.train.run_folder import load_run

SPLITS = ("train", "val", "test_same", "test_cross")


@pytest.fixture(scope="module")
def loaded(tiny_run):
    cfg, model, _, _ = load_run(tiny_run, "best")
    return cfg, model


def _data(cfg, root, splits=SPLITS):
    """(datasets, one batch of every sample of `splits`)."""
    noise = NoiseSetting(translation_m=10.0, orientation_deg=180.0)
    dss = [make_dataset(cfg.data, root, s, noise=noise, experiment_seed=0, cache=None, mono=False,
                        keys=ORACLE_KEYS) for s in splits]
    items = [ds[i] for ds in dss for i in range(len(ds))]
    return dss, collate(items)


def _tensors(prep):
    g, n, t = prep.ground, prep.nodes, prep.target
    return (g.emb + g.rel + g.depth + g.logvar + [n.uv, n.emb, n.rel, n.depth, n.scale,
            prep.points_cam, prep.cam_z] + t.emb + t.rel + [t.center, t.mpp])


@pytest.mark.parametrize("which", ["tiny_dataset", "tiny_pinhole_dataset"])
@torch.no_grad()
def test_depth_swap_backprojects_the_true_depth(which, request, loaded):
    cfg, model = loaded
    root = request.getfixturevalue(which)
    (ds,), batch = _data(cfg, root, ("train",))
    prep = model.prepare(batch)
    swapped = apply_swaps(prep, batch, {"depth"})
    n_true = 0
    for i in range(len(ds)):
        depth = ds.arrays(i)["ground_depth"].astype(np.float64)           # (H, W) as loaded
        cam, _ = cameras_at(ds.metas[i], ds.ground_size, ds.sat_size)
        uv = prep.nodes.uv[i].double().numpy()
        d = depth[np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)]
        has = d > 0
        n_true += has.sum()
        want = cam.unproject(uv, d)                                        # numpy camera object
        got = swapped.points_cam[i].double().numpy()
        np.testing.assert_allclose(got[has], want[has], rtol=1e-5, atol=1e-4)
        # no truth (sky): the predicted point stays
        np.testing.assert_array_equal(got[~has], prep.points_cam[i].numpy()[~has])
        np.testing.assert_allclose(swapped.nodes.depth[i].numpy()[has], d[has], rtol=1e-6)
        # z-depth for pinhole, range for equirect
        measured = got[:, 2] if cam.model == "pinhole" else np.linalg.norm(got, axis=-1)
        np.testing.assert_allclose(measured[has], d[has], rtol=1e-5)
    assert n_true >= len(ds)  # the check compared real nodes, not only sky


@torch.no_grad()
def test_full_oracle_ranks_the_true_pose_on_top_and_localizes(tiny_dataset, loaded):
    cfg, model = loaded
    _, batch = _data(cfg, tiny_dataset)
    prep = apply_swaps(model.prepare(batch), batch, set(SWAPS))
    true = batch.pose_true
    n_xy, n_yaw = 17, 32
    scores = model.score(prep, grid_hypotheses(true, n_xy, n_yaw, 8.0, math.pi))[0]
    at_true = scores[:, centre_index(n_xy, n_yaw)]
    above = (scores > at_true[:, None] + 1e-6).double().mean(1)   # share of the grid above it
    # top 5 %, not 2 %: the 12-step run's weights are chaotic in float rounding (a rounding-
    # level change of the scoring, 2026-12-23, moved its step-10 loss by 0.1 and the samples
    # within the top 2 % from 9 to 7 of 12; within 5 %: 10 and 10, the model alone 2 and 3)
    assert (above < 0.05).double().mean() >= 2 / 3, above
    alone = model.score(model.prepare(batch), grid_hypotheses(true, n_xy, n_yaw, 8.0, math.pi))[0]
    above_alone = (alone > alone[:, centre_index(n_xy, n_yaw)][:, None] + 1e-6).double().mean(1)
    assert (above_alone < 0.05).double().mean() <= 1 / 3, above_alone   # the swaps did it

    # a 1 m x 11.25 deg grid: on this 12-step model the score's peaks are narrow (a 2 m x
    # 22.5 deg grid's median swung between 2.6 and 4.1 m with sub-level changes of the tiles)
    scfg = SearchConfig(search="exhaustive", n_xy=21, n_yaw=32, max_xy_m=10.0, max_yaw_deg=180)
    res = localize(model, batch, scfg, prep=prep)
    err = pose_errors(res.pose.double().numpy(), true.double().numpy())["loc_err_m"]
    init = pose_errors(batch.pose_init.double().numpy(), true.double().numpy())["loc_err_m"]
    assert np.median(err) < np.median(init), (err, init)


@torch.no_grad()
def test_apply_swaps_copies_and_swaps_match_the_labels(tiny_dataset, loaded):
    cfg, model = loaded
    (ds,), batch = _data(cfg, tiny_dataset, ("val",))
    prep = model.prepare(batch)
    before = [t.clone() for t in _tensors(prep)]
    out = {name: apply_swaps(prep, batch, swaps) for name, swaps in ROWS.items()}
    for t, b in zip(_tensors(prep), before):
        assert torch.equal(t, b)
    assert out["none"] is not prep
    with pytest.raises(ValueError, match="unknown oracle swap"):
        apply_swaps(prep, batch, {"dpeth"})

    a = out["all"]
    S = batch.sat.shape[-1]
    for i in range(len(ds)):
        arr = ds.arrays(i)
        uv = prep.nodes.uv[i].numpy()
        cls = arr["ground_semantic"][np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)]
        emb = a.nodes.emb[i].numpy()
        assert emb.shape == (len(uv), 7)
        for c, e in zip(cls, emb):
            want = np.zeros(7)
            if c != 0:
                want[c] = 1
            np.testing.assert_array_equal(e, want)
        np.testing.assert_array_equal(a.nodes.rel[i].numpy(), np.where((cls == 0) | (cls == 6),
                                                                         -10.0, 0.0))
        for emb_map, rel_map in zip(a.target.emb, a.target.rel):
            s = emb_map.shape[-1]
            src = np.floor((np.arange(s) + 0.5) * S / s).astype(int)   # pixel holding the centre
            lab = arr["sat_semantic"][src[:, None], src[None, :]]
            np.testing.assert_array_equal(emb_map[i].argmax(0).numpy()[lab > 0], lab[lab > 0])
            assert (emb_map[i].sum(0).numpy() == (lab > 0)).all()
            np.testing.assert_array_equal(rel_map[i, 0].numpy(),
                                          np.where((lab == 0) | (lab == 6), -10.0, 0.0))
    # each single swap touches only its part
    same = lambda a, b: all(x is y for x, y in zip(a, b))
    d, s, r = out["depth"], out["semantics"], out["reliability"]
    assert d.nodes.emb is prep.nodes.emb and same(d.target.rel, prep.target.rel)
    assert s.points_cam is prep.points_cam and s.nodes.rel is prep.nodes.rel
    assert r.nodes.emb is prep.nodes.emb and same(r.target.emb, prep.target.emb)
    assert not (d.points_cam is prep.points_cam or same(s.target.emb, prep.target.emb))


def test_run_gives_five_rows_and_the_figure(tiny_run, tiny_dataset, loaded, tmp_path):
    cfg, model = loaded
    out = oracle.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path / "fig", max_samples=2)
    json.dumps(out)
    assert list(out["rows"]) == ["none", "depth", "semantics", "reliability", "all"]
    for row in out["rows"].values():
        for k in ("loc_mean_m", "loc_median_m", "ori_mean_deg", "ori_median_deg",
                  "loc_recall_1", "loc_recall_3", "loc_recall_5", "search_miss_rate"):
            assert math.isfinite(row[k]), (k, row)
        assert row["n"] == 2
    assert out["figures"] == ["oracle.png"]
    assert (tmp_path / "fig" / "oracle.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # "none" is the plain evaluation of the first setting
    setting = cfg.eval.settings[0]
    recs = predict(model, eval_dataset(cfg.data, cfg.eval, tiny_dataset, "test_same", setting, None), cfg.eval,
                   setting, "test_same", torch.device("cpu"), max_samples=2)
    m = localization_metrics(np.array([[r["pred"][k] for k in ("x", "y", "yaw_rad")] for r in recs]),
                             np.array([[r["true"][k] for k in ("x", "y", "yaw_rad")] for r in recs]),
                             None)
    assert out["rows"]["none"]["loc_median_m"] == pytest.approx(m["loc_median_m"], abs=1e-9)
    assert out["rows"]["none"]["ori_median_deg"] == pytest.approx(m["ori_median_deg"], abs=1e-9)
