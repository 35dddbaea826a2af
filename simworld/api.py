"""The testbed as a library: a town built on demand, any pose rendered in memory.

    import simworld
    town = simworld.load_town("tiny", seed=0)            # built once per process
    pose = town.random_poses(1, seed=0)[0]                # where a ground camera may stand
    pair = town.pair(pose, offset_m=(3.0, -2.0))          # tile centred 3 m west, 2 m north of it
    pair.ground.rgb, pair.ground.depth, pair.satellite.semantic    # numpy arrays
    batch = cross.to_batch([pair], ground_size=(128, 64), sat_size=128)   # what CROSS eats (cross/data/pairs.py)

Everything follows ../shared/SPEC.md exactly as the datasets do (frames, yaw CCW from east in
degrees, pixel convention, depth = z-depth / range / height per camera model, void = 0), with
the same renderers, so a pose that works here works on a generated dataset and back. Results
depend only on (scenario, seed, town index, pose, appearance seed): bit-identical across runs
and processes. The pytest plugin (`simworld.pytest_plugin`) builds its fixtures on this module.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from simworld.config import ConfigError
from simworld.dataset.layout import build_meta
from simworld.geometry import GROUND_CAMERAS, GroundCamera, OrthoCamera, ground_T_world_cam
from simworld.jobs import capture_renderer, ground_camera, render_scene
from simworld.paths import SCENARIOS_DIR
from simworld.render import framebuffer_px, sample_appearance
from simworld.sampling import (
    _camera_z, _tile_mpp, _uniform_in, camera_free_space, town_config, town_slots,
)
from simworld.scenario import Scenario, load_scenario
from simworld.town.build import build_town

_APPEARANCE_STREAM = 0xA99


@dataclass(frozen=True)
class Pose:
    """A ground camera pose (SPEC section 1): x east, y north, z up (camera centre, metres),
    yaw in degrees CCW from east (the optical axis / panorama centre column)."""
    x: float
    y: float
    z: float
    yaw_deg: float

    @property
    def T_world_cam(self) -> np.ndarray:
        """(4, 4) camera-to-world transform of SPEC's ground camera frame."""
        return ground_T_world_cam(self.x, self.y, self.z, math.radians(self.yaw_deg))


@dataclass(frozen=True)
class View:
    """One render: rgb (H, W, 3) uint8; depth (H, W) float32 metres (z-depth for pinhole,
    range for equirect, world z of the top surface for ortho); semantic (H, W) uint8 class
    ids (simworld.classes); instance (H, W) uint16; `camera` the exact camera model."""
    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray
    camera: GroundCamera | OrthoCamera


@dataclass(frozen=True)
class Pair:
    """A ground view at `pose` and a satellite tile centred at `pose` + `offset_m`."""
    ground: View
    satellite: View
    pose: Pose
    town_id: str
    sample_id: str

    @property
    def offset_m(self) -> tuple[float, float]:
        """(east, north) metres from the tile centre to the true position."""
        c = self.satellite.camera.center
        return (self.pose.x - c[0], self.pose.y - c[1])

    @property
    def position_px(self) -> np.ndarray:
        """(u, v) of the true position in the satellite tile (SPEC ortho model)."""
        return self.satellite.camera.project(np.array([self.pose.x, self.pose.y]))

    def meta(self) -> dict:
        """The pair's meta.json content (SPEC section 3), as a dataset would store it."""
        p = self.pose
        return build_meta(self.sample_id, self.town_id, "test_same", self.ground.camera,
                          p.x, p.y, p.z, p.yaw_deg, self.satellite.camera)


class Town:
    """Town `index` of a scenario (same-area towns first, then cross-area, as generation
    numbers them), with its renderer. Build with `load_town` (cached) or directly."""

    def __init__(self, scenario: Scenario, index: int = 0):
        slots = town_slots(scenario)
        if not 0 <= index < len(slots):
            raise ConfigError(f"scenario {scenario.name!r} has {len(slots)} towns; index "
                              f"{index} is out of range.")
        self.scenario, self.index = scenario, index
        self.town = build_town(town_config(scenario, index), slots[index].seed)
        self.town_id: str = self.town.town_id
        self._free = None
        self._renderer = None
        self._renderer_size = 0

    # -- poses ---------------------------------------------------------------------------------

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the town in metres."""
        return self.town.bounds

    def free_space(self):
        """Where a ground camera may stand (shapely), by the scenario's placement rules."""
        if self._free is None:
            self._free = camera_free_space(self.town, self.scenario)
        return self._free

    def random_poses(self, n: int, seed: int = 0) -> list[Pose]:
        """`n` valid ground poses, uniform over the free space and in yaw, from `seed`."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), self.index, 0x905E]))
        out = []
        for _ in range(int(n)):
            x, y = _uniform_in(self.free_space(), rng)
            yaw = float(rng.uniform(-180.0, 180.0))
            out.append(Pose(x, y, _camera_z(self.town, self.scenario, x, y, rng), yaw))
        return out

    def is_free(self, x: float, y: float) -> bool:
        """True where a ground camera may stand."""
        return bool(shapely.contains_xy(self.free_space(), x, y))

    # -- rendering -----------------------------------------------------------------------------

    def _render_with(self, size: int):
        """The renderer, rebuilt once if a camera needs a larger framebuffer."""
        if self._renderer is None or size > self._renderer_size:
            self.close()
            self._renderer_size = max(size, 64)
            self._renderer = capture_renderer(render_scene(self.town),
                                              self.scenario.render.backend, self._renderer_size)
        return self._renderer

    def _appearance(self, view: str, appearance_seed: int):
        rng = np.random.default_rng(np.random.SeedSequence(
            [_APPEARANCE_STREAM, self.index, int(appearance_seed), view == "satellite"]))
        return sample_appearance(self.scenario.appearance, view, rng)

    def ground_camera(self) -> GroundCamera:
        """The scenario's ground camera model at its full resolution."""
        return ground_camera(self.scenario)

    def render_ground(self, pose: Pose, camera: GroundCamera | None = None,
                      appearance_seed: int = 0) -> View:
        """The ground view at `pose` with `camera` (default: the scenario's)."""
        cam = camera if camera is not None else self.ground_camera()
        if not isinstance(cam, GroundCamera):
            raise ConfigError(f"a ground view needs a ground camera (one of "
                              f"{', '.join(c.__name__ for c in GROUND_CAMERAS.values())}), got "
                              f"{type(cam).__name__}.")
        r = self._render_with(framebuffer_px(cam))
        v = r.render_ground(cam, pose.T_world_cam, self._appearance("ground", appearance_seed))
        return View(v.rgb, v.depth, v.semantic, v.instance, cam)

    def render_satellite(self, center: tuple[float, float], size: int | None = None,
                         mpp: float | None = None, appearance_seed: int = 0) -> View:
        """The orthographic tile of `size` px (default: the scenario's) at `mpp` metres per
        pixel (default: the scenario's, VIGOR cities' for 'vigor') centred at world `center`."""
        cam = OrthoCamera(int(size or self.scenario.satellite.size),
                          float(mpp if mpp is not None else self.tile_mpp()),
                          (float(center[0]), float(center[1])))
        v = self._render_with(cam.size).render_ortho(
            cam, self._appearance("satellite", appearance_seed))
        return View(v.rgb, v.depth, v.semantic, v.instance, cam)

    def tile_mpp(self) -> float:
        return _tile_mpp(self.scenario, town_slots(self.scenario)[self.index])

    def pair(self, pose: Pose, offset_m: tuple[float, float] = (0.0, 0.0), *,
             camera: GroundCamera | None = None, sat_size: int | None = None,
             mpp: float | None = None, appearance_seed: int = 0) -> Pair:
        """Ground view at `pose`, satellite tile centred at pose - offset_m, so that the
        pair's `offset_m` (position minus tile centre) is the one asked for."""
        center = (pose.x - float(offset_m[0]), pose.y - float(offset_m[1]))
        g = self.render_ground(pose, camera, appearance_seed)
        s = self.render_satellite(center, sat_size, mpp, appearance_seed)
        sid = (f"api_{self.index}_{pose.x:+.3f}_{pose.y:+.3f}_{pose.yaw_deg:+.2f}"
               .replace("+", "p").replace("-", "m"))
        return Pair(g, s, pose, self.town_id, sid)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return f"Town({self.scenario.name!r}, index={self.index}, town_id={self.town_id!r})"


def resolve_scenario(scenario: str | Path) -> Path:
    """A scenario file, or the name of one shipped in scenarios/ ('tiny', 'vigor-like')."""
    p = Path(scenario)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    shipped = SCENARIOS_DIR / f"{scenario}.yaml"
    if not shipped.is_file():
        names = sorted(q.stem for q in SCENARIOS_DIR.glob("*.yaml"))
        raise ConfigError(f"no scenario named {scenario!r}; shipped: {', '.join(names)} (or "
                          f"pass a YAML path).")
    return shipped


@functools.lru_cache(maxsize=8)
def _cached_town(path: str, seed: int | None, index: int) -> Town:
    return Town(load_scenario(path, seed), index)


def load_town(scenario: str | Path = "tiny", seed: int | None = None, index: int = 0) -> Town:
    """Town `index` of a scenario (a shipped name or a YAML path) with `seed` overriding the
    scenario's seed; built once per process and reused (do not close it)."""
    return _cached_town(str(resolve_scenario(scenario).resolve()), seed, int(index))


__all__ = ["Pose", "View", "Pair", "Town", "load_town", "resolve_scenario"]
