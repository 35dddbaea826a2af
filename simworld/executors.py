"""Where `simworld generate` renders its samples: in this process (`--workers 1`), a local
`ProcessPool` of spawned workers (`--executor process`, the default; it builds the towns too,
overlapped with rendering) or Ray actors (`--executor ray`). Both hand jobs out through
`TownAffineQueue`.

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

import collections
import contextlib
import multiprocessing as mp
import os
import pickle
import queue
import socket
import sys
import threading
import traceback
from concurrent.futures import ThreadPoolExecutor
from collections.abc import Callable, Sequence
from pathlib import Path

from simworld import stages
from simworld.config import ConfigError
from simworld.dataset.errors import DatasetError
from simworld.dataset.manifest import WRITING_MARKER
from simworld.dataset.writer import DatasetWriter
from simworld.jobs import SampleJob, SampleRenderer, build_with_files, render_scenes
from simworld.render import gl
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
             writer: DatasetWriter, out: str, *, executor: str,
             on_done: Callable[[int], object], workers: int = 1,
             ray_address: str | None = None) -> None:
    """Render and write `jobs` of the built `towns` with `workers` Ray actors (`executor`
    "ray") or in this process. `on_done(1)` per sample. (A local process pool renders
    through `ProcessPool.run`, which builds the towns as well.)"""
    if executor == "ray":
        run_ray(jobs, scenario_dict, render_scenes(towns, jobs), out, workers=workers,
                on_done=on_done, address=ray_address)
        return
    renderer = SampleRenderer(scenario, render_scenes(towns, jobs))
    try:
        for job in jobs:
            writer.write_sample(renderer.render(job))
            on_done(1)
    finally:
        renderer.close()


class TownAffineQueue:
    """Jobs handed out one at a time, each worker kept on one town until that town's jobs run
    out: a worker builds a renderer per town it renders (~0.5 s and a GL context for a
    vigor-like town), so mixing towns costs builds. A worker whose town is done moves to the
    town with most jobs left that no other worker holds, else to the one with most jobs left.
    Plan order within a town. Which worker renders a job never changes its bytes."""

    def __init__(self, jobs: Sequence[SampleJob]):
        self._left: dict[str, collections.deque] = {}
        self._town: dict[object, str] = {}
        self.add(jobs)

    def add(self, jobs: Sequence[SampleJob]) -> None:
        """More jobs (a town that arrived while others render), after those already queued."""
        for j in jobs:
            self._left.setdefault(j.town_id, collections.deque()).append(j)

    def __len__(self) -> int:
        return sum(len(q) for q in self._left.values())

    def pop(self, worker) -> SampleJob | None:
        """The next job for `worker` (any hashable key), None when every job is handed out."""
        town = self._town.get(worker)
        if not self._left.get(town):
            held = {t for w, t in self._town.items() if w != worker and self._left.get(t)}
            open_ = [t for t, q in self._left.items() if q]
            if not open_:
                return None
            free = [t for t in open_ if t not in held] or open_
            town = max(free, key=lambda t: len(self._left[t]))   # first such town on ties
            self._town[worker] = town
        return self._left[town].popleft()


class ProcessPool:
    """`workers` spawned processes for `simworld generate`: they build the towns and render +
    write the samples, overlapped (`run`: the towns still being built while those already in
    render), or either alone (`build_towns`, `render`).

    Each worker holds one SampleRenderer (a renderer per town, built on first use) and one
    DatasetWriter, and writes a sample (encode, hash, atomic files) in a second thread while
    it renders the next, so the disk waits overlap rendering; jobs go out through
    `TownAffineQueue`, two in flight per worker (the one rendering, the one writing). A worker's
    exception is re-raised here (its traceback as a note); a worker that dies (a crash in GL)
    ends the run with its exit code. Writes are atomic, so `--resume` continues either way.
    spawn, not fork: GL contexts and EGL displays must never cross a fork.
    """

    POLL_S = 1.0   # how often a wait for results checks that the workers are alive
    IN_FLIGHT = 2  # jobs per worker: one rendering while the previous one is written

    def __init__(self, workers: int):
        ctx = mp.get_context("spawn")
        self._results = ctx.Queue()
        self._tasks = [ctx.Queue() for _ in range(workers)]
        self._procs = [ctx.Process(target=_pool_worker, args=(q, self._results, i), daemon=True,
                                   name=f"simworld-worker-{i}")
                       for i, q in enumerate(self._tasks)]
        for proc in self._procs:
            proc.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def workers(self) -> int:
        return len(self._procs)

    def _send(self, wid: int, kind: str, payload) -> None:
        self._tasks[wid].put((kind, payload))

    def _receive(self):
        """(worker id, value) of the next finished task; raises the worker's error."""
        while True:
            try:
                wid, status, value = self._results.get(timeout=self.POLL_S)
            except queue.Empty:
                dead = [p for p in self._procs if not p.is_alive()]
                if dead:
                    raise RuntimeError(f"generation worker {dead[0].name} died (exit code "
                                       f"{dead[0].exitcode}); the samples written so far are "
                                       "complete: rerun with --resume to continue.") from None
                continue
            if status == "error":
                raise value
            return wid, value

    def build_towns(self, items: Sequence[tuple], on_done: Callable[[int], object]) -> list:
        """`simworld.jobs.build_with_files(config, seed, files)` of each item, in parallel, in
        `items` order."""
        towns: list = [None] * len(items)

        def arrived(index: int, built) -> tuple[list, dict]:
            towns[index] = built
            on_done(1)
            return [], {}

        self.run(items, arrived, None, None, lambda n: None)
        return towns

    def render(self, jobs: Sequence[SampleJob], scenario_dict: dict, scenes: dict, out: str,
               on_done: Callable[[int], object]) -> None:
        """Render and write `jobs` (their towns' render scenes in `scenes`) into `out`."""
        self.run([], None, scenario_dict, out, on_done, jobs, scenes)

    def run(self, items: Sequence[tuple],
            on_town: Callable[[int, object], tuple[list, dict]] | None,
            scenario_dict: dict | None, out: str | None, on_done: Callable[[int], object],
            jobs: Sequence[SampleJob] = (), scenes: dict | None = None) -> None:
        """Build the towns of `items` (`build_with_files` arguments) and render + write sample
        jobs into `out`, overlapped: `on_town(index, (town, files))` is called in this process
        as each town arrives (any order) and returns the jobs it makes ready and their towns'
        render scenes; `jobs` (with `scenes`) are ready from the start. `on_done(1)` per sample.

        A free worker builds the next town while any is left (one at a time, so an idle worker
        can take the next), else renders ready jobs, so no worker waits on a town that another
        worker could be rendering around. Each worker gets a town's render scene with its first
        job of that town (`TownAffineQueue` keeps it there), not every town's."""
        todo = list(enumerate(items))[::-1]   # pop() hands towns out in order
        ready = TownAffineQueue(jobs)
        scenes = dict(scenes or {})
        building: dict[int, int] = {}          # worker -> index of the town it builds
        in_flight = [0] * self.workers         # sample jobs sent, not yet reported
        has_scene: list[set] = [set() for _ in range(self.workers)]
        set_up = [False] * self.workers

        def feed(wid: int) -> None:
            if wid in building:
                return
            if todo and in_flight[wid] == 0:
                building[wid], item = todo.pop()
                self._send(wid, "town", item)
                return
            while in_flight[wid] < self.IN_FLIGHT and (job := ready.pop(wid)) is not None:
                if not set_up[wid]:
                    self._send(wid, "setup", (scenario_dict, out))
                    set_up[wid] = True
                if job.town_id not in has_scene[wid]:
                    self._send(wid, "scene", (job.town_id, scenes[job.town_id]))
                    has_scene[wid].add(job.town_id)
                self._send(wid, "job", job)
                in_flight[wid] += 1

        for wid in range(self.workers):
            feed(wid)
        while building or any(in_flight):
            wid, value = self._receive()
            if wid in building:   # a worker building a town has no job in flight
                index = building.pop(wid)
                stages.add(value[1])
                new_jobs, new_scenes = on_town(index, value[0])
                scenes.update(new_scenes)
                ready.add(new_jobs)
            else:
                in_flight[wid] -= 1
                stages.add(value[1])
                on_done(1)
            for w in range(self.workers):
                feed(w)

    def close(self) -> None:
        """Stop the workers (their renderers close); kill any that does not stop in 10 s."""
        for q in self._tasks:
            with contextlib.suppress(Exception):
                q.put(None)
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join()
        self._procs = []


def _pool_worker(tasks, results, wid: int) -> None:
    """Body of a ProcessPool worker: towns, a renderer set-up, towns' render scenes, jobs; None
    stops it. A town and a job report a result (a job's from the `io` thread, which writes its
    sample while the next job renders; at most one write in flight, so at most two samples in
    memory); a set-up or a scene reports only its error."""
    _exit_with_driver()
    gl.one_raster_thread()
    renderer = writer = writing = None
    io = ThreadPoolExecutor(1, thread_name_prefix="simworld-write")

    def write(sample) -> None:
        try:
            results.put((wid, "ok", (writer.write_sample(sample), stages.take())))
        except Exception as e:   # the driver re-raises it
            results.put((wid, "error", _portable(e, wid)))

    try:
        while (task := tasks.get()) is not None:
            kind, payload = task
            try:
                if kind == "job":
                    sample = renderer.render(payload)
                    if writing is not None:
                        writing.result()
                    writing = io.submit(write, sample)
                elif kind == "scene":
                    town_id, scene = payload
                    renderer.scenes[town_id] = scene
                elif kind == "town":
                    if writing is not None:   # the driver sends a town only once writes landed
                        writing.result()
                    with stages.stage("towns"):
                        value = build_with_files(*payload)
                    results.put((wid, "ok", (value, stages.take())))
                else:   # setup
                    if writing is not None:
                        writing.result()
                    scenario_dict, out = payload
                    if renderer is not None:
                        renderer.close()
                    renderer = SampleRenderer(Scenario.model_validate(scenario_dict), {})
                    writer = DatasetWriter(out)
            except Exception as e:   # the driver re-raises it
                results.put((wid, "error", _portable(e, wid)))
    finally:
        io.shutdown(wait=True)
        if renderer is not None:
            renderer.close()


def _exit_with_driver() -> None:
    """Exit this worker the moment its driver dies (killed): it must not outlive it, blocked on
    a half-sent task or still writing into a folder that a resumed run now owns. Writes are
    atomic (a killed write leaves only a temporary file, which --resume removes)."""
    parent = mp.parent_process()
    if parent is not None:
        threading.Thread(target=lambda: (parent.join(), os._exit(1)), daemon=True,
                         name="simworld-driver-watch").start()


def _portable(e: Exception, wid: int) -> Exception:
    """`e` with the worker's traceback as a note, or a RuntimeError carrying its text when `e`
    does not pickle (a queue would drop it silently and the driver would wait forever)."""
    text = "".join(traceback.format_exception(e))
    try:
        e.add_note(f"(in generation worker {wid})\n{text}")
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:
        return RuntimeError(f"generation worker {wid} failed:\n{text}")


def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    return ray


class _RenderWorker:
    """Body of a Ray actor: one SampleRenderer and one DatasetWriter for the whole run."""

    def __init__(self, scenario_dict: dict, scenes: dict, out: str):
        gl.one_raster_thread()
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
        left = TownAffineQueue(jobs)
        running: dict = {}                      # ObjectRef -> actor
        free: list = []
        done: list[str] = []
        while len(left) or running:
            while free and len(left):
                a = free.pop()
                running[a.run.remote(left.pop(actors.index(a)))] = a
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
