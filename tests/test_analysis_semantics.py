"""cross/analysis/semantics.py and features.py: metric functions by hand, the run end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from cross.analysis import semantic_metrics as M
from cross.analysis import semantics as S
from cross.analysis.features import ViewFeatures, iter_pairs, run_sources

ROAD, DEVELOPED, BUILDING, TREE = 1, 2, 3, 4


def test_kmeans_recovers_well_separated_blobs():
    rng = np.random.default_rng(3)
    centres = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], float)
    truth = np.repeat(np.array([ROAD, BUILDING, TREE, DEVELOPED]), 200)
    x = centres[np.repeat(np.arange(4), 200)] + rng.normal(0, 0.5, (800, 3))
    perm = rng.permutation(800)
    x, truth = x[perm], truth[perm]
    clusters, found = M.kmeans(x, 4, np.random.default_rng(0))
    assert M.hungarian_accuracy(truth, clusters) == 1.0
    assert M.segmentation_scores(truth, clusters)["miou"] == 1.0
    # the centres are the blob means (up to order)
    d = np.linalg.norm(found[:, None] - centres[None], axis=-1).min(1)
    assert d.max() < 0.2
    again, _ = M.kmeans(x, 4, np.random.default_rng(0))
    assert np.array_equal(clusters, again)


def test_hungarian_mapping_of_permuted_cluster_ids():
    labels = np.array([ROAD, ROAD, BUILDING, TREE, TREE, TREE, DEVELOPED, 0, 5])
    ids = {ROAD: 2, BUILDING: 0, TREE: 3, DEVELOPED: 1, 0: 1, 5: 0}
    clusters = np.array([ids[c] for c in labels])
    mapping = M.hungarian_mapping(labels, clusters, n_clusters=4)
    assert mapping.tolist() == [BUILDING, DEVELOPED, ROAD, TREE]
    sc = M.segmentation_scores(labels, clusters)      # void / terrain pixels left out
    assert sc == {"miou": 1.0, "acc": 1.0, "n": 7.0}


def test_segmentation_scores_by_hand():
    labels = np.array([ROAD, ROAD, ROAD, BUILDING, BUILDING, TREE])
    pred_cluster = np.array([0, 0, 1, 1, 1, 2])
    mapping = np.array([ROAD, BUILDING, TREE, DEVELOPED])
    sc = M.segmentation_scores(labels, pred_cluster, mapping=mapping)
    # road: tp 2, union 3; building: tp 2, union 3; tree 1/1; developed: no pixel -> left out
    assert sc["miou"] == pytest.approx((2 / 3 + 2 / 3 + 1) / 3)
    assert sc["acc"] == pytest.approx(5 / 6)


def test_css_and_recall_by_hand():
    Sm = np.array([[0.9, 0.2, 0.1],
                   [0.3, 0.4, 0.5],
                   [0.0, 0.6, 0.8]])
    m = M.css_and_recall(Sm)
    # rows: argmax 0, 2, 2 -> 2 / 3 on the diagonal; columns: argmax 0, 2, 2 -> 2 / 3
    assert m["r1_g2s"] == pytest.approx(2 / 3)
    assert m["r1_s2g"] == pytest.approx(2 / 3)
    off = (0.2 + 0.1 + 0.3 + 0.5 + 0.0 + 0.6) / 6
    assert m["css"] == pytest.approx((0.9 + 0.4 + 0.8) / 3 - off)
    Sm2 = np.array([[1.0, 0.2, 0.1], [0.3, 1.0, 0.9], [0.0, 0.95, 0.8]])
    m2 = M.css_and_recall(Sm2)
    assert m2["r1_g2s"] == pytest.approx(2 / 3)   # row 2's best is column 1
    assert m2["r1_s2g"] == pytest.approx(2 / 3)   # column 2's best is row 1
    with pytest.raises(ValueError):
        M.css_and_recall(np.ones((1, 1)))


def test_prototypes_leave_out_absent_classes():
    feats = np.array([[1.0, 0.0], [3.0, 0.0], [0.0, 2.0], [5.0, 5.0]])
    labels = np.array([ROAD, ROAD, TREE, 0])
    protos, present = M.class_prototypes(feats, labels)
    assert present.tolist() == [True, False, True, False]     # road, building, tree, developed
    assert protos[0].tolist() == [2.0, 0.0] and protos[2].tolist() == [0.0, 2.0]
    assert np.isnan(protos[1]).all() and np.isnan(protos[3]).all()
    # map form (D, H, W) with labels (H, W) gives the same
    p2, pr2 = M.class_prototypes(feats.T.reshape(2, 2, 2), labels.reshape(2, 2))
    assert np.array_equal(pr2, present) and np.allclose(p2[present], protos[present])
    # a class absent from the satellite view is dropped from S for that pair
    s_protos, s_present = M.class_prototypes(np.array([[1.0, 0.1], [0.2, 1.0], [0.0, 1.0]]),
                                             np.array([ROAD, BUILDING, BUILDING]))
    Sfull, m = M.pair_consistency(protos, present, s_protos, s_present)
    assert np.isfinite(Sfull).sum() == 1            # only road is in both views
    assert m is None                                # < 2 shared classes: left out of R@1 / CSS


def test_pixel_sample_is_a_uniform_subset_independent_of_chunking():
    def draw(chunks):
        ps = M.PixelSample(50, np.random.default_rng(7))
        start = 0
        for n in chunks:
            sel = ps.offer(n)
            ps.push(idx=start + sel)
            start += n
        return ps.columns()["idx"]
    a, b = draw([100, 100, 100]), draw([300])
    assert len(a) == 50 and len(set(a.tolist())) == 50
    assert np.array_equal(a, b)                     # keys drawn in the same order
    assert len(draw([10, 5])) == 15                 # fewer than m: everything


def test_lazy_upsampling_equals_interpolate():
    torch.manual_seed(0)
    low = torch.randn(5, 3, 7)
    ref = F.interpolate(low[None], size=(12, 28), mode="bilinear", align_corners=False)[0]
    vf = ViewFeatures(low, (12, 28), (12 / 3, 28 / 7))
    assert np.allclose(vf.full(), ref.numpy(), atol=1e-5)
    blocks = [c for _, c in vf.rows(max_floats=5 * 28 * 5)]     # 5-row blocks
    assert [c.shape[1] for c in blocks] == [5, 5, 2]
    flat = np.array([0, 27, 100, 335])
    assert np.allclose(vf.sample(flat), ref.reshape(5, -1)[:, flat].T.numpy(), atol=1e-5)


def test_backbone_map_of_a_dinov2_encoder():
    from cross.analysis.features import backbone_map
    from cross.models.encoders import DinoV2Encoder
    torch.manual_seed(0)
    enc = DinoV2Encoder("dinov2_vits14", None, feat_dim=8, fp16=False).eval()
    img = torch.rand(1, 3, 32, 64)
    f, stride = backbone_map(enc, img)
    # resized to 28 x 70 (multiples of 14): a 2 x 5 patch grid covering the image
    assert f.shape == (1, 384, 2, 5) and stride == (16.0, 12.8)
    x = F.interpolate((img - enc.mean) / enc.std, size=(28, 70), mode="bilinear",
                      align_corners=False, antialias=True)
    (want,) = enc.vit.get_intermediate_layers(x, n=[11], reshape=True)
    assert torch.allclose(f, want)


def _pairs(tiny_run, tiny_dataset):
    cfg, dev, sources = run_sources(tiny_run)
    return list(iter_pairs(cfg, tiny_dataset, "test_same", sources, dev, run_dir=tiny_run))


def test_features_are_deterministic_and_differ_before_training(tiny_run, tiny_dataset):
    a, b = _pairs(tiny_run, tiny_dataset), _pairs(tiny_run, tiny_dataset)
    assert set(a[0].sources) == {"trained", "untrained"}          # cnn: no backbone row
    for p, q in zip(a, b):
        assert p.sample_id == q.sample_id
        for name in p.sources:
            for v in ("ground", "sat"):
                x, y = getattr(p.sources[name], v), getattr(q.sources[name], v)
                assert np.array_equal(x.full(), y.full())
                assert np.array_equal(x.rel.numpy(), y.rel.numpy())
            assert np.array_equal(p.sources[name].depth, q.sources[name].depth)
    g = a[0].sources
    H, W = a[0].ground_semantic.shape
    assert g["trained"].ground.full().shape[1:] == (H, W)           # stride 1
    assert not np.array_equal(g["trained"].ground.full(), g["untrained"].ground.full())


def test_run_end_to_end(tiny_run, tiny_dataset, tmp_path):
    out = S.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path / "sem", max_pixels=3000)
    json.dumps(out)
    assert set(out["rows"]) == {"trained", "untrained"}
    for row in out["rows"].values():
        assert set(row) == {"seg_miou", "seg_acc", "seg_miou_ground", "seg_miou_sat",
                            "seg_acc_ground", "seg_acc_sat", "r1_g2s", "r1_s2g", "css"}
        for k in ("seg_miou", "seg_acc", "seg_miou_ground", "seg_miou_sat", "seg_acc_ground",
                  "seg_acc_sat", "r1_g2s", "r1_s2g"):
            assert 0.0 <= row[k] <= 1.0, k
        assert -2.0 <= row["css"] <= 2.0
        # the best of the 4! one-to-one mappings beats their average, n / 4 correct
        assert row["seg_acc"] >= 0.25 - 1e-9
    assert out["figures"] == ["semantics_pca.png", "semantics_similarity.png"]
    for f in out["figures"]:
        assert (tmp_path / "sem" / f).stat().st_size > 1000
    again = S.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path / "sem2", max_pixels=3000)
    assert again["rows"] == out["rows"]


def test_consistency_rows_match_numpy_on_the_collected_features(tiny_run, tiny_dataset, tmp_path):
    pairs = _pairs(tiny_run, tiny_dataset)
    out = S.run(tiny_run, tiny_dataset, "test_same", out_dir=tmp_path, max_pixels=500)
    for name in ("trained", "untrained"):
        ms = []
        for p in pairs:
            o = p.sources[name]
            gp, gpr = M.class_prototypes(o.ground.full(), p.ground_semantic)
            sp, spr = M.class_prototypes(o.sat.full(), p.sat_semantic)
            _, m = M.pair_consistency(gp, gpr, sp, spr)
            if m is not None:
                ms.append(m)
        assert ms, "the tiny test split should have pairs with >= 2 shared classes"
        for k in ("r1_g2s", "r1_s2g", "css"):
            assert out["rows"][name][k] == pytest.approx(np.mean([m[k] for m in ms]), abs=1e-6)
