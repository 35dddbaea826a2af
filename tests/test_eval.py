"""Metrics from a hand-made predictions file equal hand-computed values; `cross eval` writes
every SPEC section 5 key at the top level and per setting."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from cross.evaluation.metrics import METRIC_KEYS, metrics_file, read_predictions


def _rec(sid, setting, pred, true, infer_s=0.5):
    o, t, s = setting
    p = lambda v: {"x": v[0], "y": v[1], "yaw_rad": math.radians(v[2])}
    return {"sample_id": sid, "split": "test", "setting": f"ori{o}_t{t}_{s}",
            "orientation_noise_deg": o, "translation_noise_m": t, "search": s,
            "pred": p(pred), "true": p(true), "init": p(true), "infer_s": infer_s}


def test_metrics_of_a_hand_made_file(tmp_path):
    A, B = (180, 20, "c2f"), (0, 20, "exhaustive")
    # true heading east (yaw 0): longitudinal = dx, lateral = -dy
    rows = [
        _rec("a", A, (3.0, 4.0, 10.0), (0.0, 0.0, 0.0)),        # 5 m, 10 deg
        _rec("b", A, (1.0, 0.0, -179.0), (0.0, 0.0, 179.0)),    # 1 m, 2 deg (wraps)
        _rec("c", A, (0.0, 0.5, 90.0), (0.0, 0.0, 90.0)),       # 0.5 m, 0 deg; heading north
        _rec("d", A, (10.0, 10.0, 0.5), (10.0, 7.0, 0.0)),      # 3 m, 0.5 deg
        _rec("a", B, (0.0, 2.0, 0.0), (0.0, 0.0, 0.0), 0.25),   # 2 m, 0 deg
    ]
    path = tmp_path / "predictions-test.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    doc = metrics_file(read_predictions(path), "test")
    assert doc["setting"] == "ori180_t20_c2f" and doc["n"] == 4
    assert doc["loc_mean_m"] == pytest.approx((5 + 1 + 0.5 + 3) / 4)
    assert doc["loc_median_m"] == pytest.approx((1 + 3) / 2)
    assert doc["ori_mean_deg"] == pytest.approx((10 + 2 + 0 + 0.5) / 4)
    assert doc["ori_median_deg"] == pytest.approx((0.5 + 2) / 2)
    # strictly below: 1 m is not < 1, 3 m not < 3, 5 m not < 5
    assert doc["loc_recall"] == {"1": 0.25, "3": 0.5, "5": 0.75}
    assert doc["ori_recall"] == {"1": 0.5, "3": 0.75, "5": 0.75}
    # |lateral|: a 4, b sin 1deg (heading 179deg, error 1 m east), c 0 (north: the 0.5 m error
    # is forward), d 3 (east heading, error 3 m north = left) -> median (sin 1deg + 3) / 2
    # |longitudinal|: a 3, b cos 1deg, c 0.5, d 0 -> median (0.5 + cos 1deg) / 2
    s1, c1 = math.sin(math.radians(1)), math.cos(math.radians(1))
    assert doc["lateral_median_m"] == pytest.approx((s1 + 3) / 2)
    assert doc["longitudinal_median_m"] == pytest.approx((0.5 + c1) / 2)
    assert doc["fps"] == pytest.approx(4 / 2.0)
    assert [s["setting"] for s in doc["by_setting"]] == ["ori180_t20_c2f", "ori0_t20_exhaustive"]
    b = doc["by_setting"][1]
    assert (b["n"], b["loc_median_m"], b["ori_median_deg"], b["fps"]) == (1, 2.0, 0.0, 4.0)
    assert (b["orientation_noise_deg"], b["translation_noise_m"], b["search"]) == (0, 20,
                                                                                   "exhaustive")
    assert "centre_loc_median_m" not in b          # records without the tile centre
    # with it: the error of always answering the tile centre, here (0, 0): a 0, b 0, c 0, d 12.2
    for r in rows:
        r["sat_center"] = {"x": 0.0, "y": 0.0}
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    doc = metrics_file(read_predictions(path), "test")
    assert doc["centre_loc_median_m"] == pytest.approx(0.0)
    assert doc["by_setting"][1]["centre_loc_median_m"] == pytest.approx(0.0)
    rows[1]["sat_center"] = {"x": 3.0, "y": -4.0}   # b truth (0, 0): 5 m -> median (0 + 5) / 2
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    doc = metrics_file(read_predictions(path), "test")
    assert doc["centre_loc_median_m"] == pytest.approx(2.5)


def test_cross_eval_writes_every_spec_key(tiny_run, tiny_dataset):
    p = subprocess.run([sys.executable, "-m", "cross.cli", "eval", str(tiny_run), "--data",
                        str(tiny_dataset), "--split", "test_same", "--no-progress"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    doc = json.loads((tiny_run / "metrics-test_same.json").read_text())
    for obj in [doc] + doc["by_setting"]:
        for k in METRIC_KEYS:
            assert k in obj, k
        assert set(obj["loc_recall"]) == {"1", "3", "5"} == set(obj["ori_recall"])
        assert obj["n"] == 2 and obj["fps"] > 0
        assert obj["search"] in ("exhaustive", "c2f")
    assert [(s["orientation_noise_deg"], s["search"]) for s in doc["by_setting"]] == \
        [(180, "c2f"), (180, "exhaustive"), (0, "c2f")]
    preds = read_predictions(tiny_run / "predictions-test_same.jsonl")
    assert len(preds) == 6
    # the tile centre each record carries is the sample's, so centre_loc_median_m is exact
    from simworld.dataset.reader import read_meta
    for r in preds:
        meta = read_meta(tiny_dataset, r["sample_id"])
        assert [r["sat_center"]["x"], r["sat_center"]["y"]] == pytest.approx(
            meta["satellite"]["center"], abs=1e-4)
    assert doc["centre_loc_median_m"] >= 0
    # the file alone reproduces the metrics
    again = metrics_file(preds, "test_same")
    assert again["loc_median_m"] == pytest.approx(doc["loc_median_m"])
    # known orientation: the predicted yaw is the initial one, which is the true one here
    assert all(r["ori_err_deg"] < 1e-3 for r in preds if r["orientation_noise_deg"] == 0)


def test_cross_eval_refuses_a_missing_split(tiny_run, tiny_dataset):
    p = subprocess.run([sys.executable, "-m", "cross.cli", "eval", str(tiny_run), "--data",
                        str(tiny_dataset), "--split", "nope"], capture_output=True, text=True)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_subset_spread_takes_evenly_spaced_samples(tiny_run, tiny_dataset):
    """eval.subset 'spread': a max-samples cut keeps samples floor(i n / k) of the split (all
    of a trajectory dataset's drives), 'first' the first k; by sample id on a real run."""
    import torch

    from cross.evaluation.predict import eval_dataset, predict, subset_indices
    from cross.train.run_folder import load_run
    assert subset_indices(10, 3, "first") == [0, 1, 2]
    assert subset_indices(10, 3, "spread") == [0, 3, 6]
    assert subset_indices(600, 150, "spread")[-1] == 596 and subset_indices(7, 7, "spread") == list(range(7))
    with pytest.raises(ValueError, match="subset"):
        subset_indices(10, 3, "random")
    cfg, model, _, _ = load_run(tiny_run, "best")
    setting = cfg.eval.settings[0]
    ds = eval_dataset(cfg.data, cfg.eval, tiny_dataset, "train", setting, None)
    ids = [ds[i]["sample_id"] for i in range(len(ds))]
    assert len(ids) >= 4
    for how, want in (("first", ids[:2]), ("spread", [ids[0], ids[len(ids) // 2]])):
        ev = cfg.eval.model_copy(update={"subset": how})
        recs = predict(model, ds, ev, setting, "train", torch.device("cpu"), max_samples=2)
        assert [r["sample_id"] for r in recs] == want


def test_an_interrupted_evaluation_resumes_from_its_last_batch(tiny_run, tiny_dataset, tmp_path,
                                                              monkeypatch, capsys):
    """`cross eval` stopped after 4 of its 9 batches (3 settings x 3 batches of the 6 train
    samples) keeps those 8 records in predictions-train.partial.jsonl; the rerun predicts only
    the other 10 and writes the same predictions as an uninterrupted evaluation. A partial file
    of other inputs (another sample cut) is not used."""
    import shutil

    import cross.train.run_folder as rf
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("predictions-*", "metrics-*"))
    whole = rf.evaluate_run(run, tiny_dataset, "train", progress=False)
    want = read_predictions(run / "predictions-train.jsonl")
    assert len(want) == 18
    (run / "predictions-train.jsonl").unlink()

    real_predict, batches = rf.predict, []

    def interrupted_predict(*a, on_batch, **kw):
        def sink(records):
            if len(batches) == 4:
                raise KeyboardInterrupt   # the session ends here
            batches.append(len(records))
            on_batch(records)
        return real_predict(*a, on_batch=sink, **kw)

    monkeypatch.setattr(rf, "predict", interrupted_predict)
    with pytest.raises(KeyboardInterrupt):
        rf.evaluate_run(run, tiny_dataset, "train", progress=False)
    partial = run / "predictions-train.partial.jsonl"
    lines = partial.read_text().splitlines()
    body = [json.loads(l) for l in lines[1:]]
    assert [d for d in body if "end_of_batch" in d] == [{"end_of_batch": 2}] * 4
    assert not (run / "predictions-train.jsonl").exists()
    # Mark the kept records (a real rerun would recompute them with the same values); then
    # a crash mid-write of batch 4: one of its records written, the next torn, no end line.
    # That batch is predicted again, so the rest is batched as before.
    kept = [dict(d, infer_s=-1.0) for d in body if "end_of_batch" not in d]
    assert len(kept) == 8
    def batches_text(recs):   # records in batches of 2, each closed by its end line
        return "".join(json.dumps(r) + "\n" + ('{"end_of_batch": 2}\n' if i % 2 else "")
                       for i, r in enumerate(recs))
    partial.write_text(lines[0] + "\n" + batches_text(kept[:6]) + json.dumps(kept[6]) + "\n"
                       + '{"sample_id": "tor')

    made = []
    def counting_predict(*a, on_batch, **kw):
        out = real_predict(*a, on_batch=on_batch, **kw)
        made.extend(out)
        return out
    monkeypatch.setattr(rf, "predict", counting_predict)
    again = rf.evaluate_run(run, tiny_dataset, "train", progress=False)
    assert "resuming the train evaluation (6 predictions kept" in capsys.readouterr().err
    got = read_predictions(run / "predictions-train.jsonl")
    assert len(made) == 12 and not partial.exists()
    assert [r["infer_s"] for r in got[:6]] == [-1.0] * 6
    strip = lambda recs: [{k: v for k, v in r.items() if k != "infer_s"} for r in recs]
    assert strip(got) == strip(want)
    keys = [k for k in METRIC_KEYS if k != "fps"]
    assert [again[k] for k in keys] == [whole[k] for k in keys]

    # A partial file written for another sample cut starts over.
    partial.write_text(lines[0] + "\n" + batches_text(kept))
    made.clear()
    rf.evaluate_run(run, tiny_dataset, "train", max_samples=4, progress=False)
    assert len(made) == 12 and not partial.exists()
    assert all(r["infer_s"] >= 0 for r in read_predictions(run / "predictions-train.jsonl"))


def test_a_finished_split_is_reused_only_for_the_same_inputs(tiny_run, tiny_dataset, tmp_path,
                                                             monkeypatch):
    """After an evaluation, predictions-SPLIT.key.json records its inputs; `reuse=True` (the
    experiment runner's call, e.g. after a stop between two splits) returns the metrics without
    predicting when they match, and predicts again when they do not."""
    import shutil

    import cross.train.run_folder as rf
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("predictions-*", "metrics-*"))
    first = rf.evaluate_run(run, tiny_dataset, "test_same", progress=False)
    key = json.loads((run / "predictions-test_same.key.json").read_text())["partial_predictions"]
    assert key["split"] == "test_same" and len(key["checkpoint_sha256"]) == 64
    real_predict, calls = rf.predict, []
    monkeypatch.setattr(rf, "predict", lambda *a, **kw: calls.append(1) or real_predict(*a, **kw))
    assert rf.evaluate_run(run, tiny_dataset, "test_same", progress=False, reuse=True) == first
    assert calls == []
    rf.evaluate_run(run, tiny_dataset, "test_same", max_samples=1, progress=False, reuse=True)
    assert len(calls) == 3                                   # other inputs: the 3 settings again
    rf.evaluate_run(run, tiny_dataset, "test_same", max_samples=1, progress=False)
    assert len(calls) == 6                                   # without reuse: always predicted
