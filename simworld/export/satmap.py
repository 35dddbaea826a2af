"""Satellite views re-rendered from a dataset's own towns, beyond its stored tiles.

A stored tile covers only its own square (kitti-like: 100 m around a point within +-20 m of
the camera). HighlyAccurate's loader rotates the GPS-centred satmap by the heading, shifts it
by up to +-20 m and crops 512 px, so a satmap resampled from the stored tile is black over up to
a third of that crop, and the black band moves with the ground-truth shift: a shortcut. Here
each town of the dataset is rebuilt from dataset.json's resolved scenario (a town is fully
determined by its config and seed) and the view is rendered with the satellite capture's
vehicles and the sample's own satellite appearance (re-planned from the scenario exactly as
generation drew it), so inside the stored tile's square the render is the stored tile, pixel for
pixel (tests/test_export_satmap.py renders at the stored camera and compares bytes).

Beyond the town's edge the world is continued by a terrain skirt: one flat ring of the town's
own grass (class terrain) just below its lowest ground, out to `SKIRT_M` metres, so nothing a
satmap shows is void. Only exports see the skirt; datasets never contain it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simworld.classes import TERRAIN
from simworld.dataset.errors import DatasetError
from simworld.geometry import OrthoCamera
from simworld.jobs import build_towns, capture_renderer, render_scene
from simworld.render import sample_appearance
from simworld.sampling import plan_scenario
from simworld.scenario import Scenario
from simworld.scene import SceneObject

SKIRT_M = 400.0   # beyond the town edge: more than any satmap reaches from a camera inside


def skirt(bounds: tuple[float, float, float, float], z: float, instance_id: int,
          rgb, texture: str | None, reach_m: float = SKIRT_M) -> SceneObject:
    """A flat square ring at height z from the rectangle `bounds` out to `reach_m` beyond it
    (8 triangles, facing up; texture coordinates xy / 4 as the terrain's)."""
    x0, y0, x1, y1 = bounds
    X0, Y0, X1, Y1 = x0 - reach_m, y0 - reach_m, x1 + reach_m, y1 + reach_m
    v = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1],
                  [X0, Y0], [X1, Y0], [X1, Y1], [X0, Y1]], float)
    # outer i+4 -> outer j+4 -> inner j -> inner i, counter-clockwise seen from above
    faces = []
    for i in range(4):
        j = (i + 1) % 4
        faces += [[i + 4, j + 4, j], [i + 4, j, i]]
    verts = np.column_stack([v, np.full(len(v), z)])
    return SceneObject("terrain_skirt", TERRAIN, instance_id, verts, np.array(faces), rgb,
                       texture, v * 0.25 if texture else None)


class SatelliteRenderer:
    """Renders any OrthoCamera of a dataset's towns at a sample's satellite appearance.

    `render(meta, camera)` -> (S, S, 3) uint8 RGB. Towns and renderers are built on first use.
    DatasetError (one sentence) if the dataset's scenario cannot rebuild its towns (e.g. a
    synthetic test dataset) or a sample id is not in the scenario's plan.
    """

    def __init__(self, dataset_root: str | Path, doc: dict, backend: str | None = None):
        self.root = Path(dataset_root)
        try:
            self.scenario = Scenario.model_validate(doc.get("scenario"))
        except Exception:
            raise DatasetError(f"{self.root / 'dataset.json'}: its 'scenario' is not a simworld "
                               f"scenario, so its towns cannot be re-rendered (export with "
                               f"satmap='tile').") from None
        self.backend = backend or self.scenario.render.backend
        self.towns = {t.town_id: t for t in build_towns(self.scenario, progress=False)}
        plans = plan_scenario(self.scenario, list(self.towns.values()))
        self.plans = {p.sample_id: p for ps in plans.values() for p in ps}
        self._renderers: dict[tuple[str, int], object] = {}

    def _renderer(self, town_id: str, size: int):
        key = (town_id, size)
        if key not in self._renderers:
            if town_id not in self.towns:
                raise DatasetError(f"{self.root}: town {town_id!r} is not one of the scenario's "
                                   f"towns {sorted(self.towns)}.")
            town = self.towns[town_id]
            rs = render_scene(town)
            terrain = next(o for o in rs.scene.objects if o.name == "terrain")
            z = float(terrain.world_vertices()[:, 2].min()) - 0.05
            ring = skirt(town.bounds, z, max(o.instance_id for o in rs.scene.objects) + 1,
                         terrain.rgb, terrain.texture)
            self._renderers[key] = capture_renderer(rs, self.backend, size, [ring])
        return self._renderers[key]

    def render(self, meta: dict, camera: OrthoCamera) -> np.ndarray:
        plan = self.plans.get(meta["sample_id"])
        if plan is None:
            raise DatasetError(f"{self.root}: sample {meta['sample_id']!r} is not in the plan of "
                               f"its scenario; its satellite appearance cannot be redrawn.")
        app = sample_appearance(self.scenario.appearance, "satellite",
                                plan.rng("appearance_satellite"))
        return self._renderer(meta["town_id"], camera.size).render_ortho_rgb(camera, app)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
