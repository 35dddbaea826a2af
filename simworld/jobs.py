"""The unit of generation work: a sample job, and the renderer that turns jobs into samples.

`make_jobs` fixes everything a sample depends on besides the town's scene (its plan and the
ground capture's vehicles), so a job renders to the same bytes in any process; `SampleRenderer`
keeps one renderer per town and renders jobs into `SampleData`. The executors
(simworld/executors.py: serial, a process pool, Ray actors) all run these; `simworld.generate`
only plans and writes, and `simworld.api` / `simworld.export.satmap` render with
`capture_renderer`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from simworld import stages
from simworld.classes import VEHICLE
from simworld.dataset.layout import SampleData, build_meta
from simworld.geometry import GroundCamera, ground_camera_from_fov
from simworld.render import RenderOptions, framebuffer_px, make_renderer, sample_appearance
from simworld.sampling import (SamplePlan, ortho_for, satellite_tiles_px, town_config,
                               town_slots)
from simworld.scenario import Scenario
from simworld.scene import Scene, SceneObject
from simworld.town.build import build_town, differing_transients, draw_transients
from simworld.town.io import town_files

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


def ground_camera(scenario: Scenario) -> GroundCamera:
    g = scenario.ground
    return ground_camera_from_fov(g.model, g.width, g.height, g.hfov_deg)


def build_towns(scenario: Scenario, progress: bool = True, pool=None) -> list:
    """The scenario's towns in slot order; built in `pool` (simworld.executors.ProcessPool),
    one town per worker at a time, when given (the same towns: a town depends only on its
    config and seed)."""
    items = [(town_config(scenario, slot.index), slot.seed, False)
             for slot in town_slots(scenario)]
    with tqdm(total=len(items), desc="towns", unit="town", disable=not progress,
              leave=False) as bar:
        if pool is not None:
            return [town for town, _ in pool.build_towns(items, bar.update)]
        built = []
        for item in items:
            built.append(build_with_files(*item)[0])
            bar.update(1)
        return built


def build_with_files(config, seed: int, files: bool) -> tuple[object, dict[str, bytes] | None]:
    """(build_town(config, seed), its folder's files `simworld.town.io.town_files` or None):
    one town task of any executor; the files are serialised where the town is built, so pool
    workers serialise them in parallel."""
    town = build_town(config, seed)
    return town, (town_files(town) if files else None)


def _ground_vehicles(town, plan: SamplePlan, probability: float):
    """The ground capture's vehicles and how they differ from the satellite capture's."""
    drawn = draw_transients(town, plan.rng("transients"), probability)
    x, y = plan.pose[0], plan.pose[1]
    covering = town.vehicles_covering(drawn, x, y, margin=_CAMERA_VEHICLE_MARGIN_M)
    kept = [o for o, c in zip(drawn, covering) if not c]
    transients = [{"instance": o.instance_id, "class": VEHICLE, "T_world_obj": o.T_world_obj}
                  for o in differing_transients(town, kept)]
    present = {o.instance_id for o in kept}
    removed = sorted(o.instance_id for o in town.scene.transient_objects
                     if o.instance_id not in present)
    return kept, transients, removed


def make_jobs(scenario: Scenario, towns: list, plans: Iterable[SamplePlan]) -> list[SampleJob]:
    """The job of each plan (in order); `towns[p.town]` must be built for each."""
    slots = town_slots(scenario)
    jobs = []
    for p in plans:
        town = towns[p.town]
        kept, transients, removed = _ground_vehicles(town, p, scenario.transients.probability)
        jobs.append(SampleJob(p, town.town_id, slots[p.town].vigor_city, kept, transients,
                              removed))
    return jobs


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


def render_scenes(towns: list, jobs: Sequence[SampleJob]) -> dict[str, RenderScene]:
    """{town id: render scene} of the towns that `jobs` need, from `towns` (slot order; None
    for a town not built yet): what a renderer of those jobs receives."""
    needed = {j.town_id for j in jobs}
    return {t.town_id: render_scene(t) for t in towns if t is not None and t.town_id in needed}


def capture_renderer(rs: RenderScene, backend: str, size: int, extra: list[SceneObject] = ()):
    """A renderer of `rs` (`render_scene(town)`) with framebuffers of `size` px and the
    satellite capture's vehicles shown (one capture for ground and satellite views alike),
    `extra` objects added: what in-memory pairs (simworld.api) and re-rendered export views
    (simworld.export.satmap) render with."""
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
            s = self.scenario
            self._renderers[town_id] = capture_renderer(
                self.scenes[town_id], s.render.backend,
                max(framebuffer_px(self.camera), satellite_tiles_px(s)))
        return self._renderers[town_id]

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def render(self, job: SampleJob):
        s, p = self.scenario, job.plan
        app_g = sample_appearance(s.appearance, "ground", p.rng("appearance_ground"))
        app_s = sample_appearance(s.appearance, "satellite", p.rng("appearance_satellite"))
        with stages.stage("render"):
            r = self._renderer(job.town_id)
            r.set_transients(job.ground_vehicles)
            g = r.render_ground(self.camera, p.T_world_cam, app_g)
            r.set_transients(self.scenes[job.town_id].satellite_vehicles)
            sat_cam = ortho_for(p, s.satellite.size)
            semis = []
            if p.semi_centers:
                # one lit pass for the four tiles (the three semi-positives' bounding square
                # holds the positive), then the positive's labels and height alone
                sv = r.render_ortho(sat_cam, None)
                sv.rgb, *semis = r.render_ortho_rgb_tiles(
                    [sat_cam] + [ortho_for(p, s.satellite.size, c) for c in p.semi_centers], app_s)
            else:
                sv = r.render_ortho(sat_cam, app_s)
        x, y, z, yaw = p.pose
        meta = build_meta(
            p.sample_id, job.town_id, p.split, self.camera, x, y, z, float(np.degrees(yaw)),
            sat_cam, sequence=(p.sequence["id"], p.sequence["index"]) if p.sequence else None,
            transients=job.transients, semi_centers=p.semi_centers or None,
            extra={"transients_removed": job.removed, "export": {"vigor_city": job.vigor_city}})
        extra = {f"satellite_semi{i + 1}": im for i, im in enumerate(semis)}
        return SampleData(meta, g.rgb, g.depth, g.semantic, g.instance, sv.rgb, sv.depth,
                          sv.semantic, sv.instance, **extra)
