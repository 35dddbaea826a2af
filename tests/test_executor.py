"""`simworld generate --executor`: refusals that need no Ray (unknown executor; `ray` asked for
while Ray is not installed), both before any work touches --out."""

from __future__ import annotations

import sys

import pytest

from simworld.cli import main
from simworld.config import ConfigError
from simworld.generate import generate


def test_unknown_executor_is_refused_before_any_work(tiny_scenario_path, tmp_path):
    out = tmp_path / "ds"
    with pytest.raises(ConfigError, match="--executor must be one of process, ray"):
        generate(tiny_scenario_path, out, executor="dask", progress=False)
    assert not out.exists()


def test_ray_missing_gives_one_sentence_naming_the_extra(tiny_scenario_path, tmp_path,
                                                         monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    out = tmp_path / "ds"
    rc = main(["generate", str(tiny_scenario_path), "--out", str(out), "--executor", "ray",
               "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert "pip install -e .[ray]" in err and "Traceback" not in err
    assert len(err.splitlines()) == 1
    assert not out.exists()


def test_ray_actor_refuses_an_out_folder_it_cannot_see(tmp_path):
    """On a cluster --out must be shared: an actor whose node lacks the folder the driver
    created (its writing marker) says so in one sentence instead of writing elsewhere."""
    from simworld.executors import _RenderWorker
    problem = _RenderWorker({}, {}, str(tmp_path / "not-shared")).setup()
    assert problem and "shared filesystem" in problem and str(tmp_path / "not-shared") in problem
    assert not (tmp_path / "not-shared").exists()
