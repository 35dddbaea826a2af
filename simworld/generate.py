"""`simworld generate`: scenario -> towns -> sample plan -> renders -> dataset on disk.

Order of work: validate the scenario and vet --out (nothing is touched on bad input), build
the towns, write their files, plan every sample of the full scenario, keep the --limit subset,
skip samples already complete (--resume), render the rest in worker processes, write each
sample atomically, and write dataset.json last. Samples depend only on (scenario, seed, sample
id), so the bytes do not depend on the number of workers or on interruptions.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import __version__
from .classes import VEHICLE
from .config import ConfigError, check_out_dir
from .geometry import EquirectCamera, PinholeCamera, pinhole_intrinsics
from .sampling import SamplePlan, check_tiles_fit, limit_plan, ortho_for, plan_scenario, town_config, town_slots
from . import stages
from .scenario import SPLITS, Scenario, load_scenario
from .scene import SceneObject

# The camera itself must not stand inside a vehicle of its own capture.
_CAMERA_VEHICLE_MARGIN_M = 0.5


@dataclass
class SampleJob:
    """Everything a worker needs for one sample besides the town's scene."""
    plan: SamplePlan
    town_id: str
    vigor_city: str
    ground_vehicles: list[SceneObject]     # the ground capture's vehicles
    transients: list[dict]                 # meta.json 'transients' (differ from satellite)
    removed: list[int]                     # satellite vehicles absent from the ground capture


def ground_camera(scenario: Scenario):
    g = scenario.ground
    if g.model == "pinhole":
        return PinholeCamera(g.width, g.height, pinhole_intrinsics(g.width, g.height, g.hfov_deg))
    return EquirectCamera(g.width, g.height)


def build_towns(scenario: Scenario, progress: bool = True) -> list:
    from .town.build import build_town
    slots = town_slots(scenario)
    towns = []
    for slot in tqdm(slots, desc="towns", unit="town", disable=not progress, leave=False):
        towns.append(build_town(town_config(scenario, slot.index), slot.seed))
    return towns


def _ground_vehicles(town, plan: SamplePlan, probability: float):
    """The ground capture's vehicles and how they differ from the satellite capture's."""
    from shapely import contains_xy

    from .town.build import differing_transients, draw_transients

    drawn = draw_transients(town, plan.rng("transients"), probability)
    x, y = plan.pose[0], plan.pose[1]
    kept = []
    for o in drawn:
        fp = town.vehicle_footprints([o], margin=_CAMERA_VEHICLE_MARGIN_M)
        if not contains_xy(fp, x, y):
            kept.append(o)
    transients = [{"instance": o.instance_id, "class": VEHICLE, "T_world_obj": o.T_world_obj}
                  for o in differing_transients(town, kept)]
    present = {o.instance_id for o in kept}
    removed = sorted(o.instance_id for o in town.scene.transient_objects
                     if o.instance_id not in present)
    return kept, transients, removed


def make_jobs(scenario: Scenario, towns: list, plans: dict[str, list[SamplePlan]]) -> list[SampleJob]:
    slots = town_slots(scenario)
    jobs = []
    for split in SPLITS:
        for p in plans.get(split, []):
            town = towns[p.town]
            kept, transients, removed = _ground_vehicles(town, p, scenario.transients.probability)
            jobs.append(SampleJob(p, town.town_id, slots[p.town].vigor_city, kept, transients,
                                  removed))
    return jobs


# ------------------------------------------------------------------------------------ rendering


@dataclass
class RenderScene:
    """What a worker renders for one town: the static scene with every vehicle of the settled
    pool (so re-drawn captures never rebuild the renderer) and the satellite capture's set."""
    scene: object
    satellite_vehicles: list[SceneObject]


def render_scene(town) -> RenderScene:
    pool = [s.scene_object(town.config.textures) for s in town.vehicle_pool if s.settled]
    sat = town.scene.transient_objects
    sat_ids = {o.instance_id for o in sat}
    every = sat + [o for o in pool if o.instance_id not in sat_ids]
    return RenderScene(town.scene.with_transients(every), sat)


def capture_renderer(rs: RenderScene, backend: str, size: int, extra: list[SceneObject] = ()):
    """A renderer of `rs` (`render_scene(town)`) with framebuffers of `size` px and the
    satellite capture's vehicles shown (one capture for ground and satellite views alike),
    `extra` objects added: what in-memory pairs (simworld.api) and re-rendered export views
    (simworld.export.satmap) render with."""
    from .render import RenderOptions, make_renderer
    from .scene import Scene
    scene = Scene(rs.scene.objects + list(extra), rs.scene.textures, rs.scene.bounds) \
        if extra else rs.scene
    size = max(size, 64)
    r = make_renderer(scene, backend, RenderOptions(max_width=size, max_height=size))
    r.set_transients(rs.satellite_vehicles)
    return r


class SampleRenderer:
    """Renders jobs into SampleData; keeps one renderer per town (built on first use)."""

    def __init__(self, scenario: Scenario, scenes: dict[str, RenderScene]):
        self.scenario = scenario
        self.scenes = scenes
        self._renderers: dict[str, object] = {}
        self.camera = ground_camera(scenario)

    def _renderer(self, town_id: str):
        if town_id not in self._renderers:
            from .render import RenderOptions, make_renderer
            s = self.scenario
            size = max(s.ground.width, s.ground.height, s.satellite.size, s.ground.width // 4 + 2)
            opts = RenderOptions(max_width=max(size, 64), max_height=max(size, 64))
            self._renderers[town_id] = make_renderer(self.scenes[town_id].scene, s.render.backend,
                                                     opts)
        return self._renderers[town_id]

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def render(self, job: SampleJob):
        from .dataset.layout import SampleData, build_meta
        from .render import sample_appearance

        s, p = self.scenario, job.plan
        app_g = sample_appearance(s.appearance, "ground", p.rng("appearance_ground"))
        app_s = sample_appearance(s.appearance, "satellite", p.rng("appearance_satellite"))
        with stages.stage("render"):
            r = self._renderer(job.town_id)
            r.set_transients(job.ground_vehicles)
            if isinstance(self.camera, PinholeCamera):
                g = r.render_pinhole(self.camera, p.T_world_cam, app_g)
            else:
                g = r.render_equirect(self.camera, p.T_world_cam, app_g)
            r.set_transients(self.scenes[job.town_id].satellite_vehicles)
            sat_cam = ortho_for(p, s.satellite.size)
            sv = r.render_ortho(sat_cam, app_s)
            semis = [r.render_ortho(ortho_for(p, s.satellite.size, c), app_s).rgb
                     for c in p.semi_centers]
        x, y, z, yaw = p.pose
        meta = build_meta(
            p.sample_id, job.town_id, p.split, self.camera, x, y, z, float(np.degrees(yaw)),
            sat_cam, sequence=(p.sequence["id"], p.sequence["index"]) if p.sequence else None,
            transients=job.transients, semi_centers=p.semi_centers or None,
            extra={"transients_removed": job.removed, "export": {"vigor_city": job.vigor_city}})
        extra = {f"satellite_semi{i + 1}": im for i, im in enumerate(semis)}
        return SampleData(meta, g.rgb, g.depth, g.semantic, g.instance, sv.rgb, sv.depth,
                          sv.semantic, sv.instance, **extra)


_WORKER: dict = {}


def _worker_init(scenario_dict: dict, scenes: dict, out: str):
    from .dataset.writer import DatasetWriter
    _WORKER["renderer"] = SampleRenderer(Scenario.model_validate(scenario_dict), scenes)
    _WORKER["writer"] = DatasetWriter(out)


def _worker_run(job: SampleJob) -> tuple[str, dict]:
    sample = _WORKER["renderer"].render(job)
    return _WORKER["writer"].write_sample(sample), stages.take()


# ------------------------------------------------------------------------------------ driver


def library_versions() -> dict:
    import mujoco
    import numpy
    out = {"simworld": __version__, "mujoco": mujoco.__version__, "numpy": numpy.__version__}
    try:
        from pxr import Usd
        out["usd"] = ".".join(str(v) for v in Usd.GetVersion())
    except Exception:  # pragma: no cover - usd-core is a dependency
        pass
    return out


def generate(scenario_path: str | Path, out: str | Path, *, workers: int = 1, resume: bool = False,
             limit: int | None = None, seed: int | None = None, progress: bool = True,
             executor: str = "process", ray_address: str | None = None) -> dict:
    """Generate (or resume) a dataset. Returns the dataset.json dict.

    executor: "process" (a local spawn pool of `workers` processes) or "ray" (`workers` Ray
    actors, see simworld.executors; `ray_address` names a cluster). The bytes depend on neither.
    """
    from .dataset.writer import DatasetWriter
    from .executors import check_executor
    from .town.io import town_files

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
    with stages.stage("towns"):
        towns = build_towns(scenario, progress)
    with stages.stage("town_files"):   # USD and town.json
        for town in towns:
            files = town_files(town)
            if not (resume and writer.has_town_files(town.town_id, files)):
                writer.write_town_files(town.town_id, files)
    with stages.stage("plan"):
        plans = limit_plan(plan_scenario(scenario, towns), limit)
        jobs = make_jobs(scenario, towns, plans)
        todo = [j for j in jobs if not (resume and writer.is_complete(j.plan.sample_id))]
    t_towns = time.perf_counter() - t0

    bar = tqdm(total=len(todo), desc="samples", unit="sample", disable=not progress,
               dynamic_ncols=True)
    t1 = time.perf_counter()
    if executor == "ray":
        from .executors import run_ray
        needed = {j.town_id for j in todo}
        scenes = {t.town_id: render_scene(t) for t in towns if t.town_id in needed}
        run_ray(todo, resolved, scenes, str(out), workers=workers, on_done=bar.update,
                address=ray_address)
    elif workers == 1 or len(todo) <= 1:
        renderer = SampleRenderer(scenario, {t.town_id: render_scene(t) for t in towns})
        try:
            for job in todo:
                writer.write_sample(renderer.render(job))
                bar.update(1)
        finally:
            renderer.close()
    else:
        # spawn: GL contexts and EGL displays must never cross a fork
        ctx = mp.get_context("spawn")
        needed = {j.town_id for j in todo}
        scenes = {t.town_id: render_scene(t) for t in towns if t.town_id in needed}
        with ctx.Pool(workers, initializer=_worker_init,
                      initargs=(resolved, scenes, str(out))) as pool:
            for _, spent in pool.imap_unordered(_worker_run, todo, chunksize=1):
                stages.add(spent)
                bar.update(1)
    bar.close()
    t_render = time.perf_counter() - t1

    splits = {s: [p.sample_id for p in plans.get(s, [])] for s in SPLITS}
    towns_doc = {t.town_id: {"style": t.config.style, "seed": t.seed,
                             "area": slot.area, "vigor_city": slot.vigor_city}
                 for t, slot in zip(towns, town_slots(scenario))}
    doc = writer.finalize(resolved, splits, __version__,
                          extra={"libraries": library_versions(), "towns": towns_doc,
                                 "limit": limit})
    doc["_timing"] = {"towns_s": t_towns, "render_s": t_render, "rendered": len(todo),
                      "samples_per_s": len(todo) / t_render if t_render > 0 else 0.0,
                      "stages": stages.take()}   # seconds summed over every process
    return doc


MAX_WORKERS_PER_CPU = 4


def finished_dataset(out: Path, resolved: dict, limit: int | None) -> dict | None:
    """dataset.json of the finished dataset in `out` if it is the one asked for, None if `out`
    holds no finished dataset. A finished dataset of the same scenario but another --limit is
    refused (ConfigError): it is never rewritten."""
    from .dataset.manifest import WRITING_MARKER
    from .dataset.reader import read_dataset_json
    from .dataset.writer import scenario_digest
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


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))
