"""Zero-shot ground-to-ground localization (cross/analysis/geometry.py) on tiny-pinhole.

Self-reference identity: with the query frame as its own reference at its true pose, every node
back-projects with its predicted depth and projects back onto its own pixel, whatever the
weights. Each node then reads its own embedding at its own scale (cosine 1). The structure-aware
score is m = 1, the maximum possible, only when the reference's maps agree across scales: CROSS
compares a node's one embedding with the target's maps at all four scales (paper eq. 12). The
real model's cross-scale cosines are weight-dependent (< 1), so the m = 1 check uses the real
network's stride-1 maps in place of all four scales.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from simworld.dataset.errors import DatasetError
from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_dataset_json, read_meta

from cross.analysis import geometry
from cross.config import SearchConfig
from cross.data.datasets import make_dataset
from cross.data.loader import collate
from cross.evaluation.metrics import localization_metrics
from cross.evaluation.predict import EVAL_KEYS, eval_dataset, predict
from cross.models.alignment import align, to_world
from cross.models.cross_model import CrossModel, GroundMaps
from cross.models.matching import cosine, score_hypotheses
from cross.train.run_folder import load_run

SPLITS = ("train", "val", "test_same", "test_cross")


def _metas(root):
    doc = read_dataset_json(root)
    return {s: [read_meta(root, i) for i in doc["splits"][s]] for s in SPLITS}


# ---------------------------------------------------------------------------------------------
# (a) pairs


def test_ground_pairs_same_sequence_gap_apart_within_one_split(tiny_pinhole_dataset):
    metas = _metas(tiny_pinhole_dataset)
    everything = [m for ms in metas.values() for m in ms]
    seq = {m["sample_id"]: (m["sequence"]["id"], m["sequence"]["index"]) for m in everything}
    split_of = {m["sample_id"]: s for s, ms in metas.items() for m in ms}
    for gap in (1, 2, 3):
        for split, ms in metas.items():
            pairs = geometry.ground_pairs(tiny_pinhole_dataset, split, gap)
            # brute force over all ordered pairs of the split, in the split's order
            ids = [m["sample_id"] for m in ms]
            want = [(q, r) for q in ids for r in ids
                    if seq[q][0] == seq[r][0] and seq[q][1] - seq[r][1] == gap]
            assert pairs == want
            for q, r in pairs:
                assert split_of[q] == split_of[r] == split
    # every split of tiny-pinhole holds consecutive frames (the test splits exactly two)
    assert {s: len(geometry.ground_pairs(tiny_pinhole_dataset, s)) for s in SPLITS} == {
        s: len(ms) - 1 for s, ms in metas.items()}
    # train and test_same are stretches of one drive: frames `gap` apart across the two splits
    # exist for some gap, and never pair up
    cross_gaps = {seq[q][1] - seq[r][1] for q in seq for r in seq
                  if split_of[q] != split_of[r] and seq[q][0] == seq[r][0]
                  and seq[q][1] > seq[r][1]}
    assert cross_gaps
    for gap in sorted(cross_gaps)[:3]:
        for split in SPLITS:
            for q, r in geometry.ground_pairs(tiny_pinhole_dataset, split, gap):
                assert split_of[q] == split_of[r]
    with pytest.raises(ValueError, match="gap"):
        geometry.ground_pairs(tiny_pinhole_dataset, "train", 0)
    with pytest.raises(DatasetError, match="no split"):
        geometry.ground_pairs(tiny_pinhole_dataset, "nope")


def test_pairs_skip_frames_off_a_sequence():
    metas = [{"sample_id": "a", "sequence": {"id": "s", "index": 4}},
             {"sample_id": "b"},
             {"sample_id": "c", "sequence": {"id": "s", "index": 5}},
             {"sample_id": "d", "sequence": {"id": "t", "index": 6}},
             {"sample_id": "e", "sequence": {"id": "s", "index": 6}}]
    assert geometry.pairs_of(metas, 1) == [("c", "a"), ("e", "c")]
    assert geometry.pairs_of(metas, 2) == [("e", "a")]


# ---------------------------------------------------------------------------------------------
# (b) self-reference identity


class StrideOneEverywhere(CrossModel):
    """The real network, its stride-1 maps standing in for all four scales."""

    def ground_maps(self, image, *args, **kwargs):
        g = super().ground_maps(image, *args, **kwargs)
        return GroundMaps(*([maps[0]] * 4 for maps in (g.emb, g.rel, g.depth, g.logvar)))


@pytest.fixture(scope="module")
def pinhole_batch(tiny_pinhole_dataset, tiny_train_config):
    ds = make_dataset(tiny_train_config.data, tiny_pinhole_dataset, "train", noise=None,
                      experiment_seed=0, cache=None, mono=False, keys=EVAL_KEYS)
    return collate([ds[0], ds[3]])


@pytest.mark.parametrize("seed", [0, 1])
def test_self_reference_reprojects_every_node_onto_its_own_pixel(pinhole_batch,
                                                                 tiny_train_config, seed):
    torch.manual_seed(seed)
    net = CrossModel(tiny_train_config.model).eval()
    b = pinhole_batch
    with torch.no_grad():
        prep = net.prepare(b)
        target = geometry.reference_target(net, b)
        world = to_world(prep.points_cam, b.pose_true[:, None], prep.cam_z)
        uv, visible = target.project(world)
        s_t, _ = align(target, world)                              # (B, 1, L, N, E)
    assert visible.all()
    assert (uv[:, 0] - prep.nodes.uv).abs().max() < 1e-3
    c = cosine(prep.nodes.emb[:, None, None], s_t)[:, 0]         # (B, L, N)
    own = c[:, prep.nodes.scale, torch.arange(c.shape[-1])]      # node i at its scale l(i)
    assert (own - 1).abs().max() < 1e-4


@pytest.mark.parametrize("seed", [0, 1])
def test_self_reference_true_pose_scores_the_maximum(pinhole_batch, tiny_train_config, seed):
    torch.manual_seed(seed)
    net = StrideOneEverywhere(tiny_train_config.model).eval()
    b = pinhole_batch
    with torch.no_grad():
        prep = net.prepare(b)
        m, ml = score_hypotheses(prep.nodes, prep.points_cam, prep.cam_z,
                                 geometry.reference_target(net, b), b.pose_true[:, None])
    assert (m - 1).abs().max() < 1e-4 and (ml - 1).abs().max() < 1e-4
    scfg = SearchConfig(search="exhaustive", n_xy=5, n_yaw=8, max_xy_m=4.0, max_yaw_deg=180)
    res = geometry.localize_ground_to_ground(net, b, b, scfg, b.pose_true)
    centre = res.hypotheses.shape[1] // 2                         # the zero offset (odd n_xy)
    assert torch.allclose(res.hypotheses[:, centre], b.pose_true)
    assert (res.scores[:, centre] - 1).abs().max() < 1e-4
    # nothing beats the true pose (cosines <= 1, weights sum to 1) and the argmax is it or a tie
    assert (res.score - res.scores[:, centre]).max() < 1e-5
    tie = (res.pose - b.pose_true).abs().amax(-1) < 1e-5
    assert (tie | (res.score - res.scores[:, centre]).abs().lt(1e-4)).all()
    assert (res.scores.amin(1) < 0.999).all()    # the peak is a peak, not a flat map


# ---------------------------------------------------------------------------------------------
# (c) the analysis on a small run folder


@pytest.fixture(scope="module")
def pinhole_run(tiny_pinhole_dataset, tiny_train_config, tmp_path_factory):
    from cross.train.trainer import train
    out = tmp_path_factory.mktemp("geometry_run") / "run"
    c = tiny_train_config
    cfg = c.model_copy(update={
        "optim": c.optim.model_copy(update={"max_steps": 2}),
        "eval": c.eval.model_copy(update={"val_every": 0})})
    train(cfg, tiny_pinhole_dataset, out, progress=False)
    return out


def test_run_rows_metrics_and_figure(pinhole_run, tiny_pinhole_dataset, tmp_path):
    out = tmp_path / "geometry"
    doc = geometry.run(pinhole_run, tiny_pinhole_dataset, "train", out_dir=out, max_samples=3)
    json.dumps(doc)
    assert set(doc["rows"]) == {"ground_to_satellite", "ground_to_ground"}
    assert doc["figures"] == ["ground_to_ground.png"] and (out / "ground_to_ground.png").is_file()
    for row in doc["rows"].values():
        assert row["n"] == 3
        assert all(isinstance(v, float) and math.isfinite(v) for v in row.values())
        for k in ("loc_mean_m", "loc_median_m", "ori_mean_deg", "ori_median_deg",
                  "loc_recall_1", "loc_recall_3", "loc_recall_5", "ori_recall_1",
                  "ori_recall_3", "ori_recall_5", "lateral_median_m", "longitudinal_median_m",
                  "fps", "frame_distance_mean_m"):
            assert k in row
    # the first three pairs: queries train 1, 2, 3 against frames 0, 1, 2 (one drive, 1 m apart)
    pairs = geometry.ground_pairs(tiny_pinhole_dataset, "train")[:3]
    meta = {s: read_meta(tiny_pinhole_dataset, s) for p in pairs for s in p}
    dist = np.mean([math.hypot(*np.subtract(pose_of(meta[q])[:2], pose_of(meta[r])[:2]))
                    for q, r in pairs])
    assert doc["rows"]["ground_to_ground"]["frame_distance_mean_m"] == pytest.approx(dist)
    # ground_to_satellite is the normal evaluation of the same query frames
    cfg, model, _, device = load_run(pinhole_run)
    s = cfg.eval.settings[0]
    recs = predict(model, eval_dataset(cfg.data, cfg.eval, tiny_pinhole_dataset, "train", s, None), cfg.eval, s,
                   "train", device, max_samples=4)
    by_id = {r["sample_id"]: r for r in recs}
    p = lambda d: [d["x"], d["y"], d["yaw_rad"]]
    pred = np.array([p(by_id[q]["pred"]) for q, _ in pairs])
    true = np.array([p(by_id[q]["true"]) for q, _ in pairs])
    want = localization_metrics(pred, true, None)
    got = doc["rows"]["ground_to_satellite"]
    for k in ("loc_mean_m", "loc_median_m", "ori_mean_deg", "ori_median_deg"):
        assert got[k] == pytest.approx(want[k], abs=1e-4)
    # a ground-to-ground prediction lies in the search box around the noisy initial pose
    noise = s.translation_noise_m
    assert doc["rows"]["ground_to_ground"]["loc_mean_m"] <= 2 * math.sqrt(2) * noise + 1e-6
