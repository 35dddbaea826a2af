"""Where `simworld generate` renders its samples: in this process (`--workers 1`), a local spawn
pool (`--executor process`, the default) or Ray actors (`--executor ray`).

Every executor runs the same deterministic `SampleJob`s with the same `SampleRenderer`
(simworld/jobs.py) and writes each sample through `DatasetWriter`, so a dataset has
the same bytes and fingerprint whichever executor, worker count or cluster made it. It starts
`--workers N` Ray actors (1 CPU each); each builds one `SampleRenderer` (its GL contexts are
made once per actor and town, not per sample) and writes every sample it renders through
`DatasetWriter` straight into `--out`. The driver only plans, hands out jobs, shows the progress
bar and writes dataset.json last, as with the process pool.

Cluster use. `ray_address` (`--ray-address`, or the RAY_ADDRESS environment variable that
`ray.init` reads) names a running cluster, e.g. `ray://head:10001` or `auto` on a cluster node;
without either a local Ray instance is started for the run and shut down after it. On a real
cluster `--out` must be a path on a filesystem shared by every node at the same path (NFS,
Lustre, a mounted bucket...), since actors write the samples where they run; an actor that
cannot see the folder the driver created refuses to start with a sentence saying so. simworld
(same version) and its GL libraries must be installed on every node.

Scheduling. Jobs go to whichever actor is free, one in flight per actor; actors the cluster
cannot place yet (more `--workers` than free CPUs) simply get no jobs, so the run never waits
on them. An actor that fails (a render error, a lost node) ends the run with its error; writes
are atomic and a sample's bytes depend only on its job, so `--resume` continues the dataset to
the same fingerprint.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import socket
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from simworld import stages
from simworld.config import ConfigError
from simworld.dataset.errors import DatasetError
from simworld.dataset.manifest import WRITING_MARKER
from simworld.dataset.writer import DatasetWriter
from simworld.jobs import SampleJob, SampleRenderer, render_scene
from simworld.scenario import Scenario

EXECUTORS = ("process", "ray")

RAY_MISSING = ("--executor ray needs Ray, an optional extra; install it with "
               "`pip install -e .[ray]` (or `pip install \"ray[default]>=2.9\"`).")


def check_executor(executor: str) -> None:
    """Refuse an unknown executor, or `ray` without Ray installed, before any work."""
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}.")
    if executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError(RAY_MISSING) from None


def run_jobs(jobs: Sequence[SampleJob], scenario: Scenario, scenario_dict: dict, towns: list,
             writer: DatasetWriter, out: str, *, executor: str, workers: int,
             on_done: Callable[[int], object], ray_address: str | None = None) -> None:
    """Render and write `jobs` of `towns`: in this process for one worker (or one job), else in
    a spawn pool of `workers` processes or `workers` Ray actors. `on_done(1)` per sample."""
    if executor == "ray":
        run_ray(jobs, scenario_dict, _scenes(towns, jobs), out, workers=workers,
                on_done=on_done, address=ray_address)
    elif workers == 1 or len(jobs) <= 1:
        renderer = SampleRenderer(scenario, _scenes(towns, jobs))
        try:
            for job in jobs:
                writer.write_sample(renderer.render(job))
                on_done(1)
        finally:
            renderer.close()
    else:
        # spawn: GL contexts and EGL displays must never cross a fork
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_worker_init,
                      initargs=(scenario_dict, _scenes(towns, jobs), out)) as pool:
            for _, spent in pool.imap_unordered(_worker_run, jobs, chunksize=1):
                stages.add(spent)
                on_done(1)


def _scenes(towns: list, jobs: Sequence[SampleJob]) -> dict:
    """The render scenes of the towns that `jobs` need (what each worker receives)."""
    needed = {j.town_id for j in jobs}
    return {t.town_id: render_scene(t) for t in towns if t.town_id in needed}


_WORKER: dict = {}   # one renderer and writer per pool process


def _worker_init(scenario_dict: dict, scenes: dict, out: str):
    _WORKER["renderer"] = SampleRenderer(Scenario.model_validate(scenario_dict), scenes)
    _WORKER["writer"] = DatasetWriter(out)


def _worker_run(job: SampleJob) -> tuple[str, dict]:
    sample = _WORKER["renderer"].render(job)
    return _WORKER["writer"].write_sample(sample), stages.take()


def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    return ray


class _RenderWorker:
    """Body of a Ray actor: one SampleRenderer and one DatasetWriter for the whole run."""

    def __init__(self, scenario_dict: dict, scenes: dict, out: str):
        self.scenario_dict, self.scenes, self.out = scenario_dict, scenes, out
        self.renderer = self.writer = None

    def setup(self) -> str | None:
        """Build the renderer; None when ready, else one sentence saying why not."""
        if not (Path(self.out) / WRITING_MARKER).is_file():
            return (f"--out {self.out} is not visible from Ray node {socket.gethostname()}; on a "
                    f"cluster --out must be a shared filesystem path mounted at the same place "
                    f"on every node.")
        self.renderer = SampleRenderer(Scenario.model_validate(self.scenario_dict), self.scenes)
        self.writer = DatasetWriter(self.out)
        self.scenes = None
        return None

    def run(self, job) -> tuple[str, dict]:
        return self.writer.write_sample(self.renderer.render(job)), stages.take()

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def run_ray(jobs: Sequence, scenario_dict: dict, scenes: dict, out: str | Path, *,
            workers: int, on_done: Callable[[int], object] | None = None,
            address: str | None = None) -> list[str]:
    """Render and write `jobs` with `workers` Ray actors; returns the sample ids written.

    Uses the Ray instance already initialised in this process if there is one (and leaves it
    running); otherwise connects to `address` / RAY_ADDRESS, or starts a local instance, and
    shuts it down afterwards. `on_done(1)` is called per finished sample (the progress bar).
    """
    if not jobs:
        return []
    with ray_session(address) as ray:
        return _run_actors(ray, jobs, scenario_dict, scenes, out, workers, on_done)


@contextlib.contextmanager
def ray_session(address: str | None = None):
    """The Ray module, initialised: the instance already running in this process if there is
    one (left running), else `address` / RAY_ADDRESS, else a local instance started here and
    shut down on exit. Shared by generation and `cross experiment --executor ray`."""
    ray = _ray()
    started = False
    if not ray.is_initialized():
        kw = {"include_dashboard": False} if not (address or os.environ.get("RAY_ADDRESS")) else {}
        ray.init(address=address, log_to_driver=True, **kw)
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _run_actors(ray, jobs, scenario_dict, scenes, out, workers, on_done) -> list[str]:
    actors = []
    try:
        # no actor restarts: a failure (a lost node) ends the run; `--resume` continues it
        worker_cls = ray.remote(num_cpus=1, max_restarts=0)(_RenderWorker)
        scenes_ref = ray.put(scenes)
        n = max(1, min(int(workers), len(jobs)))
        cpus = int(ray.cluster_resources().get("CPU", 0))
        if 0 < cpus < n:   # each actor asks for one CPU: more would wait unplaced
            print(f"simworld: --workers {workers} exceeds the Ray cluster's {cpus} CPUs; "
                  f"using {cpus} actors.", file=sys.stderr)
            n = cpus
        actors = [worker_cls.remote(scenario_dict, scenes_ref, str(out)) for _ in range(n)]
        setting_up = {a.setup.remote(): a for a in actors}
        pending = list(reversed(jobs))          # pop() hands them out in plan order
        running: dict = {}                      # ObjectRef -> actor
        free: list = []
        done: list[str] = []
        while pending or running:
            while free and pending:
                a = free.pop()
                running[a.run.remote(pending.pop())] = a
            waiting = list(running) + list(setting_up)
            ready, _ = ray.wait(waiting, num_returns=1)
            ref = ready[0]
            if ref in setting_up:
                a = setting_up.pop(ref)
                problem = ray.get(ref)
                if problem:
                    raise DatasetError(problem)
                free.append(a)
                continue
            a = running.pop(ref)
            sid, spent = ray.get(ref)
            stages.add(spent)
            done.append(sid)
            free.append(a)
            if on_done is not None:
                on_done(1)
        # renderers hold GL contexts: close them in the actors that got that far
        ray.get([a.close.remote() for a in free])
        return done
    finally:
        for a in actors:
            ray.kill(a)
