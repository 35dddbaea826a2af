"""`cross experiment --executor ray` on a real local Ray cluster: the same rows, and each run's
folder holds the bytes a local run writes (weights, logs, metrics), resume included."""

from __future__ import annotations

import json

import pytest
import torch
import yaml

ray = pytest.importorskip("ray")

from cross.experiments.experiment import run_experiment  # noqa: E402
from cross.train import checkpoint as ckpt  # noqa: E402

from conftest import ROOT  # noqa: E402


def _timeless(doc):
    """A metrics document without its wall-clock figures (samples per second)."""
    if isinstance(doc, dict):
        return {k: _timeless(v) for k, v in doc.items() if k != "fps"}
    if isinstance(doc, list):
        return [_timeless(v) for v in doc]
    return doc


def _log(run):
    """train_log.jsonl without its wall-clock keys."""
    return [{k: v for k, v in json.loads(line).items() if k not in ("samples_per_s", "time_s")}
            for line in (run / "train_log.jsonl").read_text().splitlines()]


def _experiment(tiny_dataset, tmp_path):
    doc = yaml.safe_load((ROOT / "scenarios" / "experiments" / "tiny.yaml").read_text())
    doc["datasets"] = [{"name": "tiny", "path": str(tiny_dataset)}]
    doc["seeds"] = [0]
    doc["overrides"]["threads"] = 1
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump(doc))
    return exp


def test_ray_runs_equal_local_runs(ray_cluster, tiny_dataset, tmp_path):
    exp = _experiment(tiny_dataset, tmp_path)
    local, remote = tmp_path / "local", tmp_path / "ray"
    run_experiment(exp, local, progress=False)
    run_experiment(exp, remote, progress=False, executor="ray")
    a = json.loads((local / "results.json").read_text())
    b = json.loads((remote / "results.json").read_text())
    assert b["complete"] and len(b["rows"]) == len(a["rows"]) == 2
    for ra, rb in zip(a["rows"], b["rows"]):
        assert ra["name"] == rb["name"]
        assert _timeless(ra["metrics"]) == _timeless(rb["metrics"])
        da, db = local / ra["run_rel"], remote / rb["run_rel"]
        assert _log(da) == _log(db)
        sa, sb = ckpt.load(da / "latest.pt"), ckpt.load(db / "latest.pt")
        assert sa["model"].keys() == sb["model"].keys()
        assert all(torch.equal(sa["model"][k], sb["model"][k]) for k in sa["model"])
        ma = json.loads((da / "metrics-test_same.json").read_text())
        mb = json.loads((db / "metrics-test_same.json").read_text())
        assert _timeless(ma) == _timeless(mb)
    # resume: a finished experiment is not trained again, one lost marker is re-evaluated
    logs = {p: p.stat().st_mtime_ns for p in remote.glob("runs/*/*/train_log.jsonl")}
    next(iter(sorted(remote.glob("runs/*/*/done.json")))).unlink()
    run_experiment(exp, remote, progress=False, executor="ray")
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    again = json.loads((remote / "results.json").read_text())["rows"]
    assert [_timeless(r["metrics"]) for r in again] == [_timeless(r["metrics"]) for r in b["rows"]]


def test_unknown_executor_is_one_sentence(tiny_dataset, tmp_path):
    from simworld.config import ConfigError
    with pytest.raises(ConfigError, match="--executor must be one of local, ray"):
        run_experiment(_experiment(tiny_dataset, tmp_path), tmp_path / "o", executor="slurm")
    assert not (tmp_path / "o").exists()
