"""build_town: (TownConfig, seed) -> Town, the whole procedural pipeline in one place.

Order of draws: one child Generator per stage (SeedSequence.spawn), so changing how many
numbers one stage draws never shifts another stage's randomness.

Surface layering (why: no coplanar overlaps, exact ground truth): terrain is the
piecewise-linear grid surface h(x, y); road surfaces lie at h + ROAD_DZ and developed
surfaces (sidewalks, plazas, parking, paved lots) at h + DEVELOPED_DZ, each cut along the
terrain grid so it is exactly parallel to it; road and developed areas are disjoint, so
nothing is coplanar with anything else.
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Point
from shapely.geometry import box as sbox

from simworld.assets import load_assets
from simworld.classes import BUILDING, DEVELOPED, ROAD, TERRAIN, TREE
from simworld.scene import Scene, SceneObject
from simworld.town.buildings import Building, building_mesh, plan_buildings
from simworld.town.config import TownConfig
from simworld.town.markings import road_texcoords, road_texture
from simworld.town.meshutil import MeshBuilder, polygons_of
from simworld.town.palette import jittered_palette
from simworld.town.parcels import Parcel, make_parcels
from simworld.town.physics import settle
from simworld.town.roads import GRID, Lane, RoadNetwork, build_network
from simworld.town.styles import Style
from simworld.town.terrain import Terrain, make_terrain
from simworld.town.textures import RECIPES, facade_texture, noise_texture, paving_texture
from simworld.town.vegetation import Tree, plan_trees, tree_mesh
from simworld.town.vehicles import (
    CAR_MODELS, VehicleSlot, car_texture, footprint, initial_pose, lot_polygons, make_slots,
    plan_slots, redraw, satellite_occupancy, town_vehicle_models, vehicle_object,
)

ROAD_DZ = 0.05
DEVELOPED_DZ = 0.15
TERRAIN_ID, ROAD_ID, DEVELOPED_ID, FIRST_OBJECT_ID = 1, 2, 3, 10
PITCH = 0.65
WINDOW_RGB = RECIPES.facade.window_rgb


@dataclass
class Town:
    town_id: str
    config: TownConfig
    seed: int
    style: Style
    scene: Scene                           # static objects + the satellite capture's vehicles
    layout: dict                           # town.json content (JSON-serialisable)
    vehicle_pool: list[VehicleSlot]        # every settled slot (pose, model, colour, identity)
    satellite_vehicles: list[int]          # slot ids occupied in the satellite capture
    mjcf: str                              # the settled MuJoCo model (spec.to_xml())
    terrain: Terrain
    network: RoadNetwork
    parcels: list[Parcel]
    buildings: list[Building]
    trees: list[Tree]
    road_area: object                      # shapely: carriageways
    developed_area: object                 # shapely: sidewalks, plazas, parking, paved lots
    sidewalk_area: object                  # shapely: sidewalks only
    timings: dict = field(default_factory=dict)
    car_models: tuple = CAR_MODELS         # the vehicle models slot.model indexes

    def __repr__(self) -> str:
        return (f"Town({self.town_id!r}, style={self.style.name!r}, objects={len(self.scene.objects)}, "
                f"triangles={self.scene.triangle_count()}, slots={len(self.vehicle_pool)})")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self.scene.bounds

    @property
    def lanes(self) -> list[Lane]:
        return self.network.lanes

    def ground_height(self, x, y) -> np.ndarray:
        """z of the top ground surface (terrain, road or developed; not buildings) at (x, y)."""
        return ground_z(self.terrain, self.road_area, self.developed_area, x, y)

    def obstacles(self, clearance: float = 0.0):
        """Buildings and tree trunks (shapely), grown by `clearance` metres."""
        parts = [b.footprint for b in self.buildings]
        parts += [Point(t.x, t.y).buffer(t.trunk_r, quad_segs=3) for t in self.trees]
        g = shapely.union_all(parts) if parts else shapely.Polygon()
        return g.buffer(clearance) if clearance > 0 else g

    def free_space(self, kind: str = "road", clearance: float = 0.5):
        """Where a camera may stand: 'road', 'sidewalk', 'developed', 'street' (road ∪
        developed) or 'ground' (the whole town), minus buildings and trunks grown by
        `clearance`. Vehicles are transient and not subtracted (see vehicle_footprints)."""
        areas = {"road": self.road_area, "sidewalk": self.sidewalk_area,
                 "developed": self.developed_area,
                 "street": shapely.union(self.road_area, self.developed_area),
                 "ground": sbox(*self.bounds)}
        if kind not in areas:
            raise ValueError(f"free_space kind must be one of {sorted(areas)}, got {kind!r}")
        return areas[kind].difference(self.obstacles(clearance))

    def sample_points(self, kind: str, rng: np.random.Generator, n: int,
                      clearance: float = 0.5) -> np.ndarray:
        """n points (n, 2) uniform over free_space(kind, clearance), by rejection."""
        free = self.free_space(kind, clearance)
        if free.is_empty:
            raise ValueError(f"no free space of kind {kind!r} in town {self.town_id}")
        shapely.prepare(free)
        x0, y0, x1, y1 = free.bounds
        out = np.zeros((0, 2))
        while len(out) < n:
            c = np.stack([rng.uniform(x0, x1, 4 * n), rng.uniform(y0, y1, 4 * n)], 1)
            out = np.concatenate([out, c[shapely.contains_xy(free, c[:, 0], c[:, 1])]])
        return out[:n]

    def vehicle_footprints(self, objects: list[SceneObject], margin: float = 0.0):
        """Union of the ground footprints of vehicle objects (e.g. a capture's transients)."""
        polys = [p for p in (self.vehicle_footprint(o, margin) for o in objects) if p is not None]
        return shapely.union_all(polys) if polys else shapely.Polygon()

    def vehicle_footprint(self, o: SceneObject, margin: float = 0.0):
        """The ground footprint (Polygon) of one vehicle object; None for an object that is
        none of this town's vehicles."""
        s = self._slots_by_name.get(o.name)
        if s is None:
            return None
        T = o.T_world_obj
        yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        return footprint(T[0, 3], T[1, 3], yaw, s.car_model, margin)

    def vehicles_covering(self, objects: list[SceneObject], x: float, y: float,
                          margin: float = 0.0) -> list[bool]:
        """Per object: does its footprint grown by `margin` contain the point (x, y)? Objects
        farther than their half-diagonal are out without building a polygon (a capture has
        ~100 vehicles and every sample asks)."""
        out = []
        for o in objects:
            s = self._slots_by_name.get(o.name)
            if s is None:
                out.append(False)
                continue
            m = s.car_model
            reach = 0.5 * np.hypot(m.length + 2 * margin, m.width + 2 * margin)
            T = o.T_world_obj
            if (T[0, 3] - x) ** 2 + (T[1, 3] - y) ** 2 > (reach + 1e-6) ** 2:
                out.append(False)
            else:
                out.append(bool(shapely.contains_xy(self.vehicle_footprint(o, margin), x, y)))
        return out

    @functools.cached_property
    def _slots_by_name(self) -> dict[str, VehicleSlot]:
        return {s.name: s for s in self.vehicle_pool}

    def random_route(self, rng: np.random.Generator, length_m: float, step_m: float = 1.0):
        """A drive along lane centres through the graph: (points (N, 2), yaw (N,) radians),
        resampled every step_m; stops early at the town edge or a dead end after a U-turn."""
        lanes = self.network.lanes
        by_start: dict[int, list[Lane]] = {}
        for ln in lanes:
            by_start.setdefault(ln.start, []).append(ln)
        cur = lanes[int(rng.integers(len(lanes)))]
        pts = [cur.polyline]
        total = float(np.sum(np.linalg.norm(np.diff(cur.polyline, axis=0), axis=1)))
        while total < length_m:
            nxt = [ln for ln in by_start.get(cur.end, []) if ln.edge != cur.edge]
            if not nxt:
                break
            cur = nxt[int(rng.integers(len(nxt)))]
            pts.append(cur.polyline)
            total += float(np.sum(np.linalg.norm(np.diff(cur.polyline, axis=0), axis=1)))
        p = np.concatenate(pts)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-6])
        p = p[keep]
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        cum = np.concatenate([[0], np.cumsum(seg)])
        s = np.arange(0, min(length_m, cum[-1]), step_m)
        x, y = np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        d = p[k + 1] - p[k]
        return np.stack([x, y], 1), np.arctan2(d[:, 1], d[:, 0])


def town_id_of(config: TownConfig, seed: int) -> str:
    h = hashlib.sha256(json.dumps([config.model_dump(mode="json"), int(seed)], sort_keys=True).encode())
    return f"{config.style}_{seed}_{h.hexdigest()[:8]}"


def _curbs(geom, terrain: Terrain, z_lo: float, z_hi: float, step: float) -> MeshBuilder:
    """Vertical walls along every boundary ring of `geom`, facing out of it (CCW exteriors)."""
    mb = MeshBuilder()
    geom = shapely.normalize(geom)
    for poly in polygons_of(geom):
        poly = shapely.geometry.polygon.orient(poly, 1)
        for ring in [poly.exterior, *poly.interiors]:
            p = np.asarray(ring.coords)
            seg = []
            for a, b in zip(p[:-1], p[1:]):
                n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
                t = np.linspace(0, 1, n + 1)[:-1, None]
                seg.append(a + (b - a) * t)
            q = np.concatenate(seg + [p[:1]])
            z = terrain.height(q[:, 0], q[:, 1])
            a, b = q[:-1], q[1:]
            za, zb = z[:-1], z[1:]
            A0 = np.c_[a, za + z_lo]; B0 = np.c_[b, zb + z_lo]
            B1 = np.c_[b, zb + z_hi]; A1 = np.c_[a, za + z_hi]
            mb.add(np.stack([np.stack([A0, B0, B1], 1), np.stack([A0, B1, A1], 1)], 1).reshape(-1, 3, 3))
    return mb


def _r(a, nd=4):
    return np.round(np.asarray(a, float), nd).tolist()


def build_town(config: TownConfig, seed: int) -> Town:
    """The whole town, fully determined by (config, seed): terrain, road network, parcels,
    buildings, trees, surfaces, the settled vehicle pool and the satellite capture's vehicles.

    Instance ids: terrain 1, road 2, developed 3, then buildings and trees from 10 in order,
    then one id per vehicle slot identity (all < 65536, for uint16 instance images).
    """
    t_start = time.perf_counter()
    tm = {}
    assets = load_assets(config.assets_dir)
    style = assets.styles[config.style]          # TownConfig checked that both exist
    # this town's colours (the style's unless palette_jitter); a stream of its own
    style, tree_kinds = jittered_palette(style, assets.trees, config.palette_jitter or 0.0, seed)
    car_models, model_p = town_vehicle_models(assets, config.vehicles)
    layout_kind = style.layout if config.layout == "auto" else config.layout
    S = float(config.size_m)
    bounds = (-S / 2, -S / 2, S / 2, S / 2)
    root = np.random.SeedSequence([int(seed), 0x70A1])
    (r_terrain, r_roads, r_parcels, r_build, r_trees, r_slots, r_occ, r_tex,
     r_meshes) = (np.random.default_rng(s) for s in root.spawn(9))

    terrain = make_terrain(bounds, config.terrain_cell_m, config.terrain_relief_m, r_terrain)
    net = build_network(S, style, layout_kind, config.road_width_scale, r_roads)
    street = shapely.union_all([net.road, net.sidewalk, net.plazas], grid_size=GRID)
    tm["roads"] = time.perf_counter() - t_start
    parcels = make_parcels(S, street, style, r_parcels)
    buildings = plan_buildings(parcels, style, config.building_height_scale, r_build)
    tm["parcels"] = time.perf_counter() - t_start

    lots = lot_polygons(parcels)
    paved = [p.polygon for p in parcels if p.use == "lot" and style.paved_lots]
    developed = shapely.union_all([net.sidewalk, net.plazas, *lots, *paved], grid_size=GRID)
    developed = shapely.difference(developed, net.road, grid_size=GRID)
    building_union = shapely.union_all([b.footprint for b in buildings]) if buildings else shapely.Polygon()

    parks = shapely.union_all([p.polygon for p in parcels if p.use == "park"] + [net.plazas])
    yards = shapely.union_all([p.polygon for p in parcels if p.use == "lot" and not style.paved_lots])
    yards = yards.difference(building_union.buffer(1.0)) if not yards.is_empty else yards
    trunk_blocked = shapely.union_all([building_union.buffer(1.0), *lots, net.road])
    trees = plan_trees(style, config.tree_density, street, net.road, parks, yards, building_union,
                       trunk_blocked, r_trees, assets.trees)
    for t in trees:
        t.z = float(terrain.height(t.x, t.y))
    tm["trees"] = time.perf_counter() - t_start

    # ---- static scene objects ----------------------------------------------------------
    textures: dict[str, np.ndarray] = {}
    tex = config.textures
    if tex:
        textures["grass"] = noise_texture(style.grass_rgb, r_tex, RECIPES.grass_noise)
        textures["road"] = road_texture(style.road_rgb, r_tex)
        textures["paving"] = paving_texture(style.developed_rgb, r_tex)
        for k, wall in enumerate(style.wall_palette):
            roof = style.roof_palette[k % len(style.roof_palette)]
            tall = style.tall_windows != (k % 3 == 2)   # a few of the other pattern
            textures[f"facade_{k}"] = facade_texture(wall, roof, WINDOW_RGB, r_tex, tall=tall)
        for k, rgb in enumerate(assets.car_colours):
            textures[f"car_{k}"] = car_texture(rgb)
    objects: list[SceneObject] = []

    def add(name, cls, iid, mesh, rgb, texture=None, T=None):
        v, f, uv = mesh
        objects.append(SceneObject(name, cls, iid, v, f, rgb=tuple(float(c) for c in rgb),
                                   texture=texture if tex else None,
                                   texcoords=uv if tex else None,
                                   T_world_obj=np.eye(4) if T is None else T))

    add("terrain", TERRAIN, TERRAIN_ID, terrain.mesh(0.25), style.grass_rgb, "grass")
    road_mb = terrain.drape(net.road, ROAD_DZ)
    if road_mb.tris:
        road_mb.uvs = [road_texcoords(road_mb.tris[0][..., :2], net)]
    add("road", ROAD, ROAD_ID, road_mb.build(), style.road_rgb, "road")
    dev = terrain.drape(developed, DEVELOPED_DZ, 0.5)
    curbs = _curbs(developed, terrain, 0.0, DEVELOPED_DZ, max(1.0, terrain.cell / 4))
    for tr, uv in zip(curbs.tris, curbs.uvs):
        dev.add(tr, uv + 0.5)
    add("developed", DEVELOPED, DEVELOPED_ID, dev.build(), style.developed_rgb, "paving")
    tm["surfaces"] = time.perf_counter() - t_start
    iid = FIRST_OBJECT_ID
    for k, b in enumerate(buildings):
        mesh = building_mesh(b, terrain, style.floor_m, PITCH)
        add(f"building_{k:04d}", BUILDING, iid, mesh, style.wall_palette[b.facade], f"facade_{b.facade}")
        iid += 1
    for k, t in enumerate(trees):
        v, f, uv = tree_mesh(t, r_meshes)
        T = np.eye(4)
        T[:3, 3] = (t.x, t.y, t.z)
        rgb = tree_kinds[t.kind].rgb
        objects.append(SceneObject(f"tree_{k:04d}", TREE, iid, v, f, rgb=rgb, T_world_obj=T))
        iid += 1
    tm["meshes"] = time.perf_counter() - t_start

    # ---- vehicles: slot pool, settled once --------------------------------------------
    vehicle_base = iid + 1
    trunks = [Point(t.x, t.y).buffer(t.trunk_r + 0.2, quad_segs=2) for t in trees]
    obstacles = shapely.union_all([building_union, *trunks])
    cands = plan_slots(net, lots, obstacles, r_slots, config.max_vehicle_slots, car_models, model_p)
    slots = make_slots(cands, vehicle_base, r_slots, car_models, assets.car_colours)
    if vehicle_base + len(slots) >= 65535:
        raise ValueError("town too large: instance ids must fit in uint16 images")
    ground = ground_height_fn(terrain, net.road, developed)
    mjcf, stats = "", {"steps": 0}
    if config.physics:
        mjcf, stats = settle(slots, ground, buildings)
    else:
        for s in slots:
            s.T_world_obj = initial_pose(s, float(ground(np.array([s.x]), np.array([s.y]))[0]))
            s.settled = True
    tm["physics"] = time.perf_counter() - t_start
    occ = satellite_occupancy(slots, config.parking_density, config.lane_density, r_occ)
    for sid in occ:
        objects.append(vehicle_object(slots[sid], slots[sid], tex))

    scene = Scene(objects, textures, bounds)
    tid = town_id_of(config, seed)
    town = Town(tid, config, int(seed), style, scene, {}, slots, occ, mjcf, terrain, net, parcels,
                buildings, trees, net.road, developed, net.sidewalk, tm, car_models)
    town.layout = make_layout(town, stats)
    tm["total"] = time.perf_counter() - t_start
    return town


def ground_z(terrain, road, developed, x, y) -> np.ndarray:
    """z of the top ground surface at (x, y) (arrays broadcast): the terrain raised by the
    road's and the developed areas' surface offsets."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    z = terrain.height(x, y)
    z = z + ROAD_DZ * shapely.contains_xy(road, x, y)
    z = z + DEVELOPED_DZ * shapely.contains_xy(developed, x, y)
    return z


def ground_height_fn(terrain, road, developed):
    """`ground_z` as a function h(x, y) of prepared geometries; `.terrain` is the bare
    terrain's. The vehicle settling stands its cars on it (`Town.ground_height` is the same
    surface)."""
    shapely.prepare(road)
    shapely.prepare(developed)

    def f(x, y):
        return ground_z(terrain, road, developed, x, y)
    f.terrain = terrain.height
    return f


def draw_transients(town: Town, rng: np.random.Generator, probability: float) -> list[SceneObject]:
    """The vehicles of a ground capture, re-drawn from the settled pool: each satellite vehicle
    is kept (chance 1 - probability), else removed or moved to a free slot of its model (half
    each); slots empty in the satellite capture get a newcomer with chance probability *
    density. Ids are per vehicle identity, so a moved car keeps its instance id."""
    if not 0.0 <= probability <= 1.0:
        raise ValueError(f"probability must be in [0, 1], got {probability}")
    c = town.config
    pairs = redraw(town.vehicle_pool, town.satellite_vehicles, rng, probability,
                   c.parking_density, c.lane_density)
    return [vehicle_object(town.vehicle_pool[i], town.vehicle_pool[s], c.textures) for i, s in pairs]


def differing_transients(town: Town, ground: list[SceneObject]) -> list[SceneObject]:
    """The vehicles of a ground capture that differ from the satellite capture (moved or new),
    for meta.json `transients`; removed satellite vehicles are simply absent from `ground`."""
    sat = {o.instance_id: o.T_world_obj for o in town.scene.transient_objects}
    return [o for o in ground
            if o.instance_id not in sat or not np.array_equal(sat[o.instance_id], o.T_world_obj)]


def make_layout(town: Town, stats: dict) -> dict:
    net = town.network
    by_name = {o.name: o for o in town.scene.objects}
    return {
        "format_version": 1,
        "town_id": town.town_id,
        "seed": town.seed,
        "style": town.style.name,
        "config": town.config.model_dump(mode="json"),
        "bounds": list(town.bounds),
        "surface_offsets": {"road": ROAD_DZ, "developed": DEVELOPED_DZ},
        "terrain": {"origin": [town.terrain.x0, town.terrain.y0], "cell_m": town.terrain.cell,
                    "heights": _r(town.terrain.heights)},
        "roads": {
            "nodes": [{"id": i, "xy": _r(p)} for i, p in enumerate(net.nodes)],
            "edges": [{"id": e.id, "u": e.u, "v": e.v, "width": round(e.width, 4), "main": e.main,
                       "parking_lanes": e.parking, "polyline": _r(e.polyline)} for e in net.edges],
            "lanes": [{"id": ln.id, "edge": ln.edge, "start": ln.start, "end": ln.end,
                       "polyline": _r(ln.polyline)} for ln in net.lanes],
            "turnarounds": [_r(t) for t in net.turnarounds],
        },
        "buildings": [{"name": f"building_{k:04d}", "instance": by_name[f"building_{k:04d}"].instance_id,
                       "footprint": _r(np.asarray(b.footprint.exterior.coords)[:-1]),
                       "height": round(b.height, 4), "floors": b.floors, "roof": b.roof,
                       "base_z": round(b.base_z, 4), "eave_z": round(b.eave_z, 4),
                       "top_z": round(b.top_z, 4)} for k, b in enumerate(town.buildings)],
        "trees": [{"name": f"tree_{k:04d}", "instance": by_name[f"tree_{k:04d}"].instance_id,
                   "xyz": _r([t.x, t.y, t.z]), "trunk_r": round(t.trunk_r, 4),
                   "crown_r": round(t.crown_r, 4), "height": round(t.trunk_h + t.crown_h, 4),
                   "conifer": t.conifer} for k, t in enumerate(town.trees)],
        "parcels": [{"id": p.id, "use": p.use, "polygon": _r(np.asarray(p.polygon.exterior.coords)[:-1])}
                    for p in town.parcels],
        "vehicle_slots": [{"slot": s.slot_id, "kind": s.kind, "name": s.name, "instance": s.instance_id,
                           "model": s.model, "rgb": list(s.rgb), "colour": s.colour,
                           "settled": s.settled,
                           "T_world_obj": _r(s.T_world_obj, 6)} for s in town.vehicle_pool],
        "vehicles": [{"slot": sid, "name": town.vehicle_pool[sid].name,
                      "instance": town.vehicle_pool[sid].instance_id, "class": 6,
                      "model": town.vehicle_pool[sid].car_model.name,
                      "T_world_obj": _r(town.vehicle_pool[sid].T_world_obj, 6)}
                     for sid in town.satellite_vehicles],
        "car_models": [{"name": m.name, "length": m.length, "width": m.width,
                        "height": m.cabin_top} for m in town.car_models],
        "physics": stats,
        "objects": [{"name": o.name, "class": o.semantic_class, "instance": o.instance_id}
                    for o in town.scene.objects],
    }
