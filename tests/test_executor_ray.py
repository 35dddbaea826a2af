"""`--executor ray` against a real local Ray cluster started here (current Ray has no
`local_mode`): scenarios/tiny.yaml gives the same fingerprint as the one-worker process run.
Costs about 15 s on 2 busy cores (cluster start ~7 s, the run ~6 s) beyond the shared
`tiny_dataset` fixture.
Skipped when Ray (the optional extra `pip install -e .[ray]`) is not installed."""

from __future__ import annotations

import json

import pytest

ray = pytest.importorskip("ray")

from simworld.generate import generate  # noqa: E402


def test_ray_executor_same_fingerprint_as_one_worker(ray_cluster, tiny_dataset,
                                                     tiny_scenario_path, tmp_path, capsys):
    # 3 workers asked on 2 CPUs: capped at the cluster's CPU count, with a warning
    out = tmp_path / "ray"
    doc = generate(tiny_scenario_path, out, workers=3, executor="ray", progress=False)
    assert "exceeds the Ray cluster's 2 CPUs; using 2 actors" in capsys.readouterr().err
    ref = json.loads((tiny_dataset / "dataset.json").read_text())
    assert doc["_timing"]["rendered"] == sum(len(v) for v in ref["splits"].values())
    assert doc["fingerprint"] == ref["fingerprint"]
    assert doc["splits"] == ref["splits"]
    assert ray.is_initialized()  # generate() used the test's cluster and left it running
