"""cross experiment: the tiny grid runs, writes results.json / results.md / plots, and a second
invocation skips the finished runs."""

from __future__ import annotations

import json

import yaml

from cross.experiment import ExperimentConfig, run_experiment
from simworld.config import load_config

from conftest import ROOT


def test_shipped_experiments_validate():
    for name in ("tiny", "supervision"):
        exp = load_config(ExperimentConfig, ROOT / "scenarios" / "experiments" / f"{name}.yaml")
        assert exp.seeds
    sup = load_config(ExperimentConfig, ROOT / "scenarios" / "experiments" / "supervision.yaml")
    assert sup.grid["loss.supervision"] == ["full", "weak_2dof", "weak_3dof"]
    assert len(sup.seeds) == 3 and sup.splits == ["test_same", "test_cross"]


def test_tiny_experiment_resumes(tiny_dataset, tmp_path):
    doc = yaml.safe_load((ROOT / "scenarios" / "experiments" / "tiny.yaml").read_text())
    doc["datasets"] = [{"name": "tiny", "path": str(tiny_dataset)}]  # reuse the session dataset
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    run_experiment(exp, out, progress=False)
    res = json.loads((out / "results.json").read_text())
    assert len(res["rows"]) == 4
    fp = json.loads((tiny_dataset / "dataset.json").read_text())["fingerprint"]
    for row in res["rows"]:
        assert row["dataset_fingerprint"] == fp
        assert row["settings"]["loss.supervision"] in ("full", "weak_2dof")
        assert row["metrics"]["test_same"]["n"] == 2
    md = (out / "results.md").read_text()
    assert "supervision=full" in md and "±" in md and "spread" in md
    assert list((out / "plots").glob("cdf-*.png"))
    logs = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/train_log.jsonl")}
    assert len(logs) == 4
    # a finished run is skipped; a run that lost its done marker is re-evaluated, not retrained
    (next(iter(sorted(out.glob("runs/*/*/done.json"))))).unlink()
    run_experiment(exp, out, progress=False)
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    assert len(json.loads((out / "results.json").read_text())["rows"]) == 4
