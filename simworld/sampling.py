"""Sample planning: which town, split, ground pose, satellite tiles and seeds every sample gets.

The plan is computed once for the full scenario, before any rendering, and every sample draws
from its own generator `SeedSequence([seed, split index, k])` (or, for trajectories, from its
town's sequence generator), so a `--limit` run's samples equal the full run's and the number
of workers cannot change a byte.

- Splits: same-area towns are cut into square cells of `split_layout.cell_m`, each cell
  assigned to train / val / test_same, so those splits cover disjoint places of the same towns
  (for trajectories: disjoint stretches of the same drives). Cross-area towns are test_cross.
  A scenario with `towns.val_area` draws val from those towns alone (held-out validation
  towns); the same-area val cells then hold no samples, so train and test_same keep their cells.
- Ground poses stand in free space (roads and/or sidewalks, minus buildings, trunks and any
  crown at camera height, grown by a clearance); vehicles of the ground capture that would
  contain the camera are removed from that capture.
- Satellite tiles: 'central_quarter' puts the true position uniformly in the tile's central
  quarter (VIGOR) with three semi-positive neighbours; 'near_center' centres the tile on the
  camera up to a jitter (KITTI).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Point
from shapely.geometry import box as sbox

from simworld.config import ConfigError
from simworld.geometry import OrthoCamera, ground_T_world_cam
from simworld.scenario import CITY_MPP, CROSS_AREA_CITIES, SAME_AREA_CITIES, SPLITS, Scenario
from simworld.town.config import TownConfig

SPLIT_INDEX = {name: i for i, name in enumerate(SPLITS)}
_CELL_STREAM, _SEQ_STREAM = 0x5CE11, 0x5E0


@dataclass
class TownSlot:
    """A town of the scenario as the planner sees it."""
    index: int                # position in the scenario's town list (TownsConfig.entries)
    area: str                 # 'same', 'cross' or 'val' (a held-out validation town)
    seed: int
    vigor_city: str


@dataclass
class SamplePlan:
    sample_id: str
    split: str
    town: int                              # index into the planner's towns
    pose: tuple[float, float, float, float]  # x, y, z, yaw (radians)
    sat_center: tuple[float, float]
    sat_mpp: float
    semi_centers: list[tuple[float, float]] = field(default_factory=list)
    sequence: dict | None = None           # {"id": str, "index": int}
    seed_words: tuple[int, ...] = ()       # SeedSequence words for appearance / transients

    @property
    def T_world_cam(self) -> np.ndarray:
        return ground_T_world_cam(*self.pose)

    def rng(self, stream: str) -> np.random.Generator:
        """Independent generator per purpose ('appearance_ground', 'transients', ...)."""
        words = [int(b) for b in stream.encode()]
        return np.random.default_rng(np.random.SeedSequence([*self.seed_words, *words]))


def town_slots(scenario: Scenario) -> list[TownSlot]:
    """Same-area, cross-area, then validation towns, with seeds and VIGOR cities."""
    out = []
    seen = {"same": 0, "cross": 0, "val": 0}
    for i, (area, t) in enumerate(scenario.towns.entries()):
        seed = t.seed if t.seed is not None else scenario.seed * 1000 + i
        cities = CROSS_AREA_CITIES if area == "cross" else SAME_AREA_CITIES
        out.append(TownSlot(i, area, int(seed), cities[seen[area] % len(cities)]))
        seen[area] += 1
    return out


def town_config(scenario: Scenario, index: int):
    """The TownConfig of town `index` (the scenario entry without its seed)."""
    entry = scenario.towns.entries()[index][1]
    return TownConfig(**entry.model_dump(exclude={"seed"}))


# ------------------------------------------------------------------------------------ regions


def split_regions(town, scenario: Scenario, index: int, usable=None) -> dict[str, object]:
    """{split: shapely region} for a same-area town: its cells dealt to train/val/test_same.
    Only cells that overlap `usable` (where cameras may stand) count when making sure every
    split that asks for samples gets a cell."""
    lay = scenario.split_layout
    xmin, ymin, xmax, ymax = town.bounds
    nx = max(1, int(np.ceil((xmax - xmin) / lay.cell_m)))
    ny = max(1, int(np.ceil((ymax - ymin) / lay.cell_m)))
    rng = np.random.default_rng(np.random.SeedSequence([scenario.seed, _CELL_STREAM, index]))
    p = np.array([1.0 - lay.val_share - lay.test_share, lay.val_share, lay.test_share])
    labels = rng.choice(3, size=nx * ny, p=p)
    # every split that asks for samples gets at least one cell
    wanted = [scenario.splits.train > 0, scenario.splits.val > 0, scenario.splits.test_same > 0]
    order = rng.permutation(nx * ny)
    live = np.ones(nx * ny, bool)
    if usable is not None:
        for c in range(nx * ny):
            i, j = c % nx, c // nx
            x0, y0 = xmin + i * lay.cell_m, ymin + j * lay.cell_m
            live[c] = usable.intersection(sbox(x0, y0, x0 + lay.cell_m, y0 + lay.cell_m)).area > 1.0
    for s in range(3):
        if wanted[s] and not np.any(labels[live] == s) and live.sum() >= 3:
            for c in order:
                if live[c] and np.sum(labels[live] == labels[c]) > 1:
                    labels[c] = s
                    break
    cells: dict[str, list] = {"train": [], "val": [], "test_same": []}
    for c, lab in enumerate(labels):
        i, j = c % nx, c // nx
        x0, y0 = xmin + i * lay.cell_m, ymin + j * lay.cell_m
        cells[("train", "val", "test_same")[lab]].append(
            sbox(x0, y0, min(x0 + lay.cell_m, xmax), min(y0 + lay.cell_m, ymax)))
    return {k: shapely.union_all(v) if v else shapely.Polygon() for k, v in cells.items()}


def camera_free_space(town, scenario: Scenario):
    """Where a ground camera may stand in `town` (shapely), before split cells."""
    g = scenario.ground
    # streets only: sidewalks and carriageways (not plazas or parking lots), as VIGOR and KITTI
    kinds = {"sidewalk": ("sidewalk",), "road": ("road",), "both": ("road", "sidewalk")}[g.placement]
    free = shapely.union_all([town.free_space(k, clearance=g.clearance_m) for k in kinds])
    # crowns reaching camera height are obstacles too (a camera inside a crown sees leaves)
    crowns = []
    for t in town.trees:
        z_cam = t.z + g.height_m
        bottom, top = t.z + t.trunk_h, t.z + t.trunk_h + t.crown_h
        if bottom - 0.5 <= z_cam + g.height_jitter_m and z_cam - g.height_jitter_m <= top + 0.5:
            crowns.append(Point(t.x, t.y).buffer(t.crown_r + g.clearance_m, quad_segs=4))
    if crowns:
        free = free.difference(shapely.union_all(crowns))
    return free


def _uniform_in(region, rng: np.random.Generator, tries: int = 2000) -> tuple[float, float]:
    """A uniform point in a shapely region by rejection from its bounding box."""
    xmin, ymin, xmax, ymax = region.bounds
    for _ in range(tries // 50):
        pts = rng.uniform([xmin, ymin], [xmax, ymax], size=(50, 2))
        inside = shapely.contains_xy(region, pts[:, 0], pts[:, 1])
        if inside.any():
            return tuple(float(v) for v in pts[int(np.argmax(inside))])
    raise ConfigError("could not place a ground pose: a split's free region is too small; "
                      "enlarge the towns or the split_layout cells.")


# ------------------------------------------------------------------------------------ tiles


def satellite_tiles_px(scenario: Scenario) -> int:
    """Side in pixels of the square that holds every satellite tile of one sample: the tile
    itself, or with semi-positives the 1.5 S square bounding the three tiles half a tile over
    (`satellite_tiles`), which the renderer draws once and crops (Renderer.render_ortho_rgb_tiles)."""
    S = scenario.satellite.size
    return S + S // 2 if scenario.satellite.semi_positives else S


def satellite_tiles(scenario: Scenario, xy, mpp: float, rng: np.random.Generator):
    """(tile centre, semi-positive centres) for a camera at world xy."""
    sat = scenario.satellite
    S = sat.size
    x, y = xy
    if sat.position == "central_quarter":
        # uniform pixel offset strictly inside the central quarter: |du|, |dv| < S/4
        du, dv = rng.uniform(-S / 4, S / 4, size=2) * (1 - 1e-6)
        cx, cy = x - du * mpp, y + dv * mpp
    else:
        j = rng.uniform(-1.0, 1.0, size=2) * sat.center_jitter_m
        cx, cy = x + j[0], y + j[1]
    semis = []
    if sat.semi_positives:
        # VIGOR semi-positives: the neighbour tiles half a tile over towards the position
        half = S / 2 * mpp
        sx = 1.0 if x >= cx else -1.0
        sy = 1.0 if y >= cy else -1.0
        semis = [(cx + sx * half, cy), (cx, cy + sy * half), (cx + sx * half, cy + sy * half)]
    return (float(cx), float(cy)), [(float(a), float(b)) for a, b in semis]


# ------------------------------------------------------------------------------------ plans


def _tile_mpp(scenario: Scenario, slot: TownSlot) -> float:
    m = scenario.satellite.mpp
    return CITY_MPP[slot.vigor_city] if m == "vigor" else float(m)


def split_area(scenario: Scenario, split: str) -> str:
    """The area whose towns hold `split`: test_cross the cross-area towns, val the validation
    towns where the scenario has any, every other split the same-area towns."""
    if split == "test_cross":
        return "cross"
    if split == "val" and scenario.towns.val_area:
        return "val"
    return "same"


def _split_towns(scenario: Scenario, slots: list[TownSlot], split: str) -> list[TownSlot]:
    area = split_area(scenario, split)
    return [s for s in slots if s.area == area]


def _camera_z(town, scenario, x, y, rng) -> float:
    g = scenario.ground
    jitter = rng.uniform(-1, 1) * g.height_jitter_m if g.height_jitter_m else 0.0
    return float(town.ground_height(np.array([x]), np.array([y]))[0] + g.height_m + jitter)


def plan_random(scenario: Scenario, slots: list[TownSlot], towns: list, split: str,
                regions: dict[int, dict], count: int | None = None,
                town: int | None = None) -> list[SamplePlan]:
    """Independent poses: sample k uses town k mod (the split's towns) and its own generator;
    the split's first `count` samples (default all), only those of town index `town` if given
    (a sample depends on its own town alone)."""
    count = getattr(scenario.splits, split) if count is None else count
    cands = _split_towns(scenario, slots, split)
    plans = []
    for k in range(count):
        slot = cands[k % len(cands)]
        if town is not None and slot.index != town:
            continue
        t = towns[slot.index]
        words = (scenario.seed, SPLIT_INDEX[split], k)
        rng = np.random.default_rng(np.random.SeedSequence(list(words)))
        region = regions[slot.index][split]
        x, y = _uniform_in(region, rng)
        yaw = float(rng.uniform(-np.pi, np.pi))
        z = _camera_z(t, scenario, x, y, rng)
        mpp = _tile_mpp(scenario, slot)
        center, semis = satellite_tiles(scenario, (x, y), mpp, rng)
        plans.append(SamplePlan(f"{split}_{k:06d}", split, slot.index, (x, y, z, yaw), center, mpp,
                                semis, None, words))
    return plans


def plan_trajectories(scenario: Scenario, slots: list[TownSlot], towns: list,
                      regions: dict[int, dict]) -> dict[str, list[SamplePlan]]:
    """Frames along drives on the road graph, frame_spacing_m apart. Drives are generated per
    town from its own generator until every split has its quota; a frame belongs to the split
    of the cell it stands in, so splits are disjoint stretches of the same drives."""
    g = scenario.ground
    need = {s: getattr(scenario.splits, s) for s in SPLITS}
    out: dict[str, list[SamplePlan]] = {s: [] for s in SPLITS}
    areas = {area: tuple(s for s in SPLITS if split_area(scenario, s) == area)
             for area in ("same", "cross", "val")}
    for area, area_splits in areas.items():
        area_slots = [s for s in slots if s.area == area]
        if not area_slots or not any(need[s] for s in area_splits):
            continue
        rngs = {s.index: np.random.default_rng(np.random.SeedSequence(
            [scenario.seed, _SEQ_STREAM, s.index])) for s in area_slots}
        counters = {s.index: 0 for s in area_slots}
        attempts = 0
        while any(len(out[s]) < need[s] for s in area_splits):
            attempts += 1
            if attempts > 2000:
                short = [s for s in area_splits if len(out[s]) < need[s]]
                raise ConfigError(f"the towns' drives cannot fill splits {short} of "
                                  f"'{scenario.name}': enlarge the towns or lower the split sizes.")
            slot = area_slots[(attempts - 1) % len(area_slots)]
            town, rng = towns[slot.index], rngs[slot.index]
            pts, yaws = town.random_route(rng, g.frames_per_sequence * g.frame_spacing_m,
                                          g.frame_spacing_m)
            seq_no = counters[slot.index]
            counters[slot.index] += 1
            seq_id = f"{town.town_id}_d{seq_no:03d}"
            free = regions[slot.index]["free"]
            ok = shapely.contains_xy(free, pts[:, 0], pts[:, 1])
            for fi, ((x, y), yaw) in enumerate(zip(pts, yaws)):
                if not ok[fi]:
                    continue
                split = next((s for s in area_splits
                              if shapely.contains_xy(regions[slot.index][s], x, y)), None)
                if split is None or len(out[split]) >= need[split]:
                    continue
                k = len(out[split])
                words = (scenario.seed, SPLIT_INDEX[split], k)
                srng = np.random.default_rng(np.random.SeedSequence(list(words)))
                z = _camera_z(town, scenario, float(x), float(y), srng)
                mpp = _tile_mpp(scenario, slot)
                center, semis = satellite_tiles(scenario, (float(x), float(y)), mpp, srng)
                out[split].append(SamplePlan(
                    f"{split}_{k:06d}", split, slot.index, (float(x), float(y), z, float(yaw)),
                    center, mpp, semis, {"id": seq_id, "index": fi}, words))
    return out


def tile_margin(scenario: Scenario, mpp: float) -> float:
    """How far (m) a camera must stay from the town edge for its whole tile to lie inside."""
    sat = scenario.satellite
    half = sat.size / 2 * mpp
    if sat.position == "central_quarter":
        return half + sat.size / 4 * mpp
    return half + sat.center_jitter_m * np.sqrt(2)


def check_tiles_fit(scenario: Scenario) -> None:
    """With satellite.inside_town, every town must be wider than two tile margins (checked
    from the scenario alone, before any work)."""
    if not scenario.satellite.inside_town:
        return
    entries = scenario.towns.entries()
    for slot in town_slots(scenario):
        m = tile_margin(scenario, _tile_mpp(scenario, slot))
        k = sum(a == slot.area for a, _ in entries[:slot.index])   # its index within its area
        size = entries[slot.index][1].size_m
        if size <= 2 * m + 10.0:
            raise ConfigError(
                f"'towns.{slot.area}_area.{k}.size_m' is {size:g}: too small for satellite tiles of "
                f"{scenario.satellite.size} px that stay inside the town (needs more than "
                f"{2 * m + 10:.0f} m); enlarge it or set satellite.inside_town: false.")


def town_regions(scenario: Scenario, slot: TownSlot, town) -> dict[str, object]:
    """{split: region, 'free': region}: where each split's cameras may stand in `town`."""
    free = camera_free_space(town, scenario)
    if scenario.satellite.inside_town:
        m = tile_margin(scenario, _tile_mpp(scenario, slot))
        xmin, ymin, xmax, ymax = town.bounds
        free = free.intersection(sbox(xmin + m, ymin + m, xmax - m, ymax - m))
    if slot.area == "same":
        cells = split_regions(town, scenario, slot.index, free)
        if scenario.towns.val_area:   # validation lives in its own towns; these cells stay unused
            del cells["val"]
        regions = {s: free.intersection(c) for s, c in cells.items()}
    else:
        regions = {"test_cross" if slot.area == "cross" else "val": free}
    regions["free"] = free
    for r in regions.values():
        shapely.prepare(r)
    return regions


def camera_regions(scenario: Scenario, towns: list) -> dict[int, dict[str, object]]:
    """{town index: `town_regions`} for the scenario's towns in slot order."""
    return {slot.index: town_regions(scenario, slot, towns[slot.index])
            for slot in town_slots(scenario)}


class TownPlanner:
    """The scenario's plans (`plan_scenario`), worked out town by town as the towns arrive, in
    any order, so `simworld generate` renders a town's samples while later towns are built.
    Independent poses depend on their own town alone and come with it; drives fill an area's
    splits round-robin over its towns, so they come once every town of that area is in."""

    def __init__(self, scenario: Scenario, limit: int | None = None):
        check_tiles_fit(scenario)
        self.scenario = scenario
        self.slots = town_slots(scenario)
        self.towns: list = [None] * len(self.slots)
        self.regions: dict[int, dict] = {}
        # what the full plan holds per split: the split's size where it has towns
        sizes = {s: getattr(scenario.splits, s) if _split_towns(scenario, self.slots, s) else 0
                 for s in SPLITS}
        self.counts = limit_counts(sizes, limit)
        self._plans: dict[str, list[SamplePlan]] = {s: [] for s in SPLITS}

    @property
    def complete(self) -> bool:
        return all(t is not None for t in self.towns)

    def add(self, index: int, town) -> list[SamplePlan]:
        """Take town `index` (slot order); returns the plans that it completes."""
        slot = self.slots[index]
        self.towns[index] = town
        self.regions[index] = town_regions(self.scenario, slot, town)
        if self.scenario.ground.sampling == "trajectory":
            area = [s for s in self.slots if s.area == slot.area]
            if any(self.towns[s.index] is None for s in area):
                return []
            drives = plan_trajectories(self.scenario, area, self.towns, self.regions)
            new = {s: p[:self.counts[s]] for s, p in drives.items()}
        else:
            new = {s: plan_random(self.scenario, self.slots, self.towns, s, self.regions,
                                  self.counts[s], town=index) if self.counts[s] else []
                   for s in SPLITS}
        for s, p in new.items():
            self._plans[s].extend(p)
        return [p for s in SPLITS for p in new[s]]

    def plans(self) -> dict[str, list[SamplePlan]]:
        """{split: [SamplePlan]} in sample order, once every town is in."""
        if not self.complete:
            raise RuntimeError("TownPlanner.plans() before every town was added")
        return {s: sorted(p, key=lambda q: q.sample_id) for s, p in self._plans.items()}


def plan_scenario(scenario: Scenario, towns: list,
                  limit: int | None = None) -> dict[str, list[SamplePlan]]:
    """{split: [SamplePlan]} for the full scenario, or its `limit_plan(..., limit)` subset;
    `towns` are built in town_slots order. Independent poses are planned for the subset alone
    (sample k of a split depends on nothing but k and its town); drives are planned whole,
    since they fill the splits in order and a scenario whose towns cannot fill them is refused
    at any limit."""
    planner = TownPlanner(scenario, limit)
    for index, town in enumerate(towns):
        planner.add(index, town)
    return planner.plans()


def limit_plan(plans: dict[str, list[SamplePlan]], limit: int | None) -> dict[str, list[SamplePlan]]:
    """SPEC `--limit N`: N of the scenario's samples spread over the splits, at least one in
    each (non-empty) split while N allows, the rest in proportion; always each split's first."""
    take = limit_counts({s: len(p) for s, p in plans.items()}, limit)
    return {s: p[:take[s]] for s, p in plans.items()}


def limit_counts(sizes: dict[str, int], limit: int | None) -> dict[str, int]:
    """How many of each split's first samples `--limit N` keeps (`limit_plan`), from the
    splits' sizes alone."""
    total = sum(sizes.values())
    if limit is None or limit >= total:
        return dict(sizes)
    take = {s: 0 for s in sizes}
    nonempty = [s for s in SPLITS if sizes.get(s)]
    for s in nonempty[:limit]:
        take[s] = 1
    left = limit - sum(take.values())
    while left > 0:
        # largest remaining share first; ties by split order (deterministic)
        s = max(nonempty, key=lambda s: (sizes[s] * limit / total - take[s], -SPLITS.index(s))
                if take[s] < sizes[s] else (-1e9, 0))
        take[s] += 1
        left -= 1
    return take


def ortho_for(plan: SamplePlan, size: int, center=None) -> OrthoCamera:
    c = plan.sat_center if center is None else center
    return OrthoCamera(size, plan.sat_mpp, (float(c[0]), float(c[1])))


def position_pixel(plan: SamplePlan, size: int) -> np.ndarray:
    """The true position's pixel in the sample's satellite tile."""
    return ortho_for(plan, size).project(np.array(plan.pose[:2]))


__all__ = ["SamplePlan", "TownSlot", "TownPlanner", "town_slots", "town_config", "plan_scenario",
           "limit_plan",
           "limit_counts", "ortho_for", "position_pixel"]
