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


# -- the process pool -------------------------------------------------------------------------

def _job(town_id: str, k: int):
    from types import SimpleNamespace
    return SimpleNamespace(town_id=town_id, k=k)


def test_town_affine_queue_keeps_each_worker_on_one_town():
    """Every job once, plan order within a town, and a worker changes town only when its town
    is done, to the biggest town nobody holds."""
    from simworld.executors import TownAffineQueue
    jobs = [_job(t, k) for k in range(6) for t in "AB"] + [_job("C", 0), _job("D", 0)]
    q = TownAffineQueue(jobs)
    seen: dict[int, list] = {0: [], 1: []}
    while len(q):
        for w in (0, 1):
            j = q.pop(w)
            if j is not None:
                seen[w].append(j)
    assert q.pop(0) is None
    got = seen[0] + seen[1]
    assert sorted((j.town_id, j.k) for j in got) == sorted((j.town_id, j.k) for j in jobs)
    towns = [[j.town_id for j in seen[w]] for w in (0, 1)]
    assert towns[0][:6] == ["A"] * 6 and towns[1][:6] == ["B"] * 6
    assert {towns[0][6], towns[1][6]} == {"C", "D"}
    for w in (0, 1):
        ks = [j.k for j in seen[w] if j.town_id == towns[w][0]]
        assert ks == sorted(ks)


def test_pool_builds_the_towns_the_driver_would(tiny_scenario_path):
    from simworld.executors import ProcessPool
    from simworld.jobs import build_towns
    from simworld.scenario import load_scenario
    from simworld.town.io import town_files
    s = load_scenario(tiny_scenario_path)
    with ProcessPool(2) as pool:
        pooled = build_towns(s, False, pool)
    here = build_towns(s, False)
    assert [t.town_id for t in pooled] == [t.town_id for t in here]
    for a, b in zip(pooled, here):
        assert town_files(a) == town_files(b)


def test_pool_worker_error_is_raised_in_the_driver(tiny_scenario_path, tmp_path):
    """A worker's exception comes back as itself, with the worker's traceback as a note."""
    from simworld.dataset.writer import DatasetWriter
    from simworld.executors import ProcessPool
    from simworld.jobs import build_towns, make_jobs
    from simworld.sampling import limit_plan, plan_scenario
    from simworld.scenario import load_scenario
    s = load_scenario(tiny_scenario_path)
    towns = build_towns(s, False)
    jobs = make_jobs(s, towns, [p for ps in limit_plan(plan_scenario(s, towns), 2).values()
                                for p in ps])
    DatasetWriter.create(tmp_path / "ds", s.resolved())
    broken = {j.town_id: None for j in jobs}   # a scene the worker's renderer cannot use
    with ProcessPool(2) as pool, pytest.raises(AttributeError) as err:
        pool.render(jobs, s.resolved(), broken, str(tmp_path / "ds"), lambda n: None)
    assert any("generation worker" in n and "Traceback" in n for n in err.value.__notes__)


def test_pool_worker_that_dies_ends_the_run_with_its_exit_code(tiny_scenario_path):
    from simworld.executors import ProcessPool
    from simworld.jobs import build_towns
    from simworld.scenario import load_scenario
    s = load_scenario(tiny_scenario_path)
    with ProcessPool(2) as pool:
        pool._procs[0].kill()
        pool._procs[0].join()
        with pytest.raises(RuntimeError, match=r"simworld-worker-0 died \(exit code -9\).*--resume"):
            build_towns(s, False, pool)


def test_another_libdeflate_is_refused_before_any_write(tmp_path, monkeypatch):
    """PNG bytes depend on the libdeflate release: a different one is refused up front."""
    import imagecodecs

    from simworld.dataset.errors import DatasetError
    from simworld.dataset.writer import DatasetWriter
    monkeypatch.setattr(imagecodecs, "deflate_version", lambda: "libdeflate 9.9")
    with pytest.raises(DatasetError, match="libdeflate 1.25.*libdeflate 9.9"):
        DatasetWriter.create(tmp_path / "ds", {"name": "x"})
    assert not (tmp_path / "ds").exists()


def test_pool_workers_exit_when_the_driver_is_killed(tmp_path):
    """kill -9 of `simworld generate` must not leave workers behind (still rendering, or
    blocked on a half-sent task) to write into a folder a resumed run now owns."""
    import os
    import signal
    import subprocess
    import time
    code = ("import time, sys\n"
            "from simworld.executors import ProcessPool\n"
            "p = ProcessPool(2)\n"
            "print(' '.join(str(q.pid) for q in p._procs), flush=True)\n"
            "time.sleep(600)\n")
    driver = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pids = [int(x) for x in driver.stdout.readline().split()]
    time.sleep(1.0)
    driver.send_signal(signal.SIGKILL)
    driver.wait()

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        with open(f"/proc/{pid}/stat") as f:   # a zombie is gone for our purpose
            return f.read().split(")")[-1].split()[0] != "Z"

    deadline = time.monotonic() + 20
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(alive(p) for p in pids)
