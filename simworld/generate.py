"""`simworld generate`: scenario -> towns -> sample plan -> renders -> dataset on disk.

Order of work: validate the scenario and vet --out (nothing is touched on bad input), then
town by town as each is built (its files serialised where it was built): write its files,
plan what it completes of the --limit subset of the full scenario's samples (each split's
first: the same samples as without it; `TownPlanner`), skip samples already complete
(--resume) and hand the rest to the renderers; with a process pool the towns still being
built overlap the samples of those already in. Each sample is written atomically and
dataset.json last. Samples depend only on (scenario, seed, sample
id), so the bytes do not depend on the number of workers or on interruptions.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy
from pxr import Usd
from tqdm import tqdm

from simworld import stages
from simworld.config import ConfigError, check_out_dir
from simworld.dataset.manifest import WRITING_MARKER
from simworld.dataset.reader import read_dataset_json
from simworld.dataset.writer import DatasetWriter, scenario_digest
from simworld.executors import ProcessPool, check_executor, run_jobs
from simworld.jobs import build_with_files, make_jobs, render_scenes
from simworld.sampling import TownPlanner, check_tiles_fit, town_config, town_slots
from simworld.scenario import SPLITS, load_scenario
from simworld.version import __version__


def library_versions() -> dict:
    # imported here, after simworld.render chose the GL platform (mujoco reads MUJOCO_GL once)
    import mujoco
    return {"simworld": __version__, "mujoco": mujoco.__version__, "numpy": numpy.__version__,
            "usd": ".".join(str(v) for v in Usd.GetVersion())}


def generate(scenario_path: str | Path, out: str | Path, *, workers: int = 1, resume: bool = False,
             limit: int | None = None, seed: int | None = None, progress: bool = True,
             executor: str = "process", ray_address: str | None = None) -> dict:
    """Generate (or resume) a dataset. Returns the dataset.json dict.

    executor: "process" (a local spawn pool of `workers` processes) or "ray" (`workers` Ray
    actors, see simworld.executors; `ray_address` names a cluster). The bytes depend on neither.
    """
    check_executor(executor)
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}.")
    if limit is not None and limit < 1:
        raise ConfigError(f"--limit must be at least 1, got {limit}.")
    if executor == "process" and workers > MAX_WORKERS_PER_CPU * (os.cpu_count() or 1):
        raise ConfigError(f"--workers {workers} is more than {MAX_WORKERS_PER_CPU} per CPU of "
                          f"this machine ({os.cpu_count()} CPUs); each worker holds a renderer.")
    check_out_dir(out)
    scenario = load_scenario(scenario_path, seed)
    check_tiles_fit(scenario)
    resolved = scenario.resolved()
    if resume:
        done = finished_dataset(Path(out), resolved, limit)
        if done is not None:   # a finished dataset stays byte-identical: nothing to do
            return {**done, "_timing": {"towns_s": 0.0, "render_s": 0.0, "rendered": 0,
                                        "samples_per_s": 0.0}}
    writer = DatasetWriter.create(out, resolved, resume=resume)

    t0 = time.perf_counter()
    stages.take()   # this call's stage totals start here
    planner = TownPlanner(scenario, limit)
    rendered = []           # the jobs handed to the renderers
    first_ready = []        # when the first of them could render

    def arrive(index: int, built) -> list:
        """A town is built: write its files, plan what it completes, and return the jobs not
        already complete (--resume)."""
        town, files = built
        towns_bar.update(1)
        with stages.stage("town_files"):
            if not (resume and writer.has_town_files(town.town_id, files)):
                writer.write_town_files(town.town_id, files)
        with stages.stage("plan"):
            jobs = make_jobs(scenario, planner.towns, planner.add(index, town))
            todo = [j for j in jobs if not (resume and writer.is_complete(j.plan.sample_id))]
        bar.update(len(jobs) - len(todo))
        if todo and not first_ready and pool is not None:
            first_ready.append(time.perf_counter())
        rendered.extend(todo)
        return todo

    def arrive_with_scenes(index: int, built) -> tuple[list, dict]:
        todo = arrive(index, built)
        return todo, render_scenes(planner.towns, todo)

    towns_bar = tqdm(total=len(planner.slots), desc="towns", unit="town", disable=not progress,
                     leave=False, position=1, dynamic_ncols=True)
    bar = tqdm(total=sum(planner.counts.values()), desc="samples", unit="sample",
               disable=not progress, position=0, dynamic_ncols=True)
    # one process pool for the towns and the samples; its start-up overlaps the driver's work
    pool = ProcessPool(workers) if executor == "process" and workers > 1 else None
    try:
        if pool is not None:   # towns built while the towns already in render
            pool.run([(town_config(scenario, s.index), s.seed, True) for s in planner.slots],
                     arrive_with_scenes, resolved, str(out), bar.update)
        else:
            todo = []
            for slot in planner.slots:
                with stages.stage("towns"):
                    built = build_with_files(town_config(scenario, slot.index), slot.seed, True)
                todo += arrive(slot.index, built)
            first_ready.append(time.perf_counter())   # here every town is built first
            run_jobs(todo, scenario, resolved, planner.towns, writer, str(out),
                     executor=executor, workers=workers, on_done=bar.update,
                     ray_address=ray_address)
    finally:
        if pool is not None:
            pool.close()
        bar.close()
        towns_bar.close()
    t_end = time.perf_counter()
    # before the first job could render nothing overlapped the towns; after it, in a pool,
    # rendering did
    t_first = first_ready[0] if first_ready else t_end
    t_towns, t_render = t_first - t0, t_end - t_first
    plans, towns = planner.plans(), planner.towns

    splits = {s: [p.sample_id for p in plans.get(s, [])] for s in SPLITS}
    towns_doc = {t.town_id: {"style": t.config.style, "seed": t.seed,
                             "area": slot.area, "vigor_city": slot.vigor_city}
                 for t, slot in zip(towns, town_slots(scenario))}
    doc = writer.finalize(resolved, splits, __version__,
                          extra={"libraries": library_versions(), "towns": towns_doc,
                                 "limit": limit})
    doc["_timing"] = {"towns_s": t_towns, "render_s": t_render, "rendered": len(rendered),
                      "samples_per_s": len(rendered) / t_render if t_render > 0 else 0.0,
                      "stages": stages.take()}   # seconds summed over every process
    return doc


MAX_WORKERS_PER_CPU = 4


def finished_dataset(out: Path, resolved: dict, limit: int | None) -> dict | None:
    """dataset.json of the finished dataset in `out` if it is the one asked for, None if `out`
    holds no finished dataset. A finished dataset of the same scenario but another --limit is
    refused (ConfigError): it is never rewritten."""
    if not (out / "dataset.json").is_file() or (out / WRITING_MARKER).exists():
        return None
    doc = read_dataset_json(out)
    if scenario_digest(doc.get("scenario")) != scenario_digest(resolved):
        return None   # DatasetWriter.create names the mismatch
    had = doc.get("limit")
    if had != limit:
        how, ask = (("without --limit", "omit --limit") if had is None
                    else (f"with --limit {had}", f"ask for --limit {had}"))
        raise ConfigError(f"{out}: a finished dataset generated {how} is never changed; {ask} "
                          f"to reuse it or generate into another --out.")
    return doc
