"""Vehicles: a few car models (body + cabin + wheels), the pool of parking / lane slots, the
satellite capture's vehicles, and re-drawing a ground capture's vehicles from the pool.

Vehicle frame: origin at the centre of the wheels' ground contact, x forward, y left, z up.
Each slot owns one vehicle identity (model, colour, instance id = VEHICLE_ID_BASE-relative);
a car moved between captures keeps its identity, so moves go only to slots of its own model,
whose settled pose for that very model the physics pass computed.

Models, weights and paint colours are data (assets/vehicles/*.yaml, assets/palettes/cars.yaml):
a model is a procedural box car (`CarModel`) or a user-supplied mesh (`MeshCarModel`, OBJ /
glTF read with trimesh). CAR_MODELS / MODEL_P / CAR_COLOURS are the shipped ones; a town with
an extra asset folder or a `vehicles` list has its own (`town_vehicle_models`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import shapely
import trimesh

from simworld.assets import Assets, MeshCar, VehicleModel, normalised, shipped
from simworld.classes import VEHICLE
from simworld.config import ConfigError
from simworld.geometry import yaw_to_R_world_obj
from simworld.scene import SceneObject
from simworld.town.meshutil import MeshBuilder, box, oriented_rect
from simworld.town.parcels import _axis
from simworld.town.roads import RoadNetwork, offset_polyline
from simworld.town.textures import RECIPES

BODY_UV, GLASS_UV, TYRE_UV = (1 / 6, 0.5), (0.5, 0.5), (5 / 6, 0.5)


def car_texture(rgb) -> np.ndarray:
    """(8, 24, 3): body colour | glass | tyre, one third each (see *_UV)."""
    img = np.zeros((8, 24, 3), np.uint8)
    img[:, :8] = np.round(np.asarray(rgb) * 255)
    img[:, 8:16] = RECIPES.car_glass_rgb8
    img[:, 16:] = RECIPES.car_tyre_rgb8
    return img


@dataclass(frozen=True)
class CarModel:
    name: str
    length: float
    width: float
    body_z: tuple[float, float]    # body box bottom, top
    cabin_len: float
    cabin_top: float
    wheel_r: float = 0.32

    def boxes(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """(lo, hi) of the collision/visual boxes: body, cabin, 4 wheels (vehicle frame)."""
        L, W = self.length, self.width
        out = [((-L / 2, -W / 2, self.body_z[0]), (L / 2, W / 2, self.body_z[1]))]
        cx = -0.08 * L
        out.append(((cx - self.cabin_len / 2, -W / 2 + 0.09, self.body_z[1] - 0.01),
                    (cx + self.cabin_len / 2, W / 2 - 0.09, self.cabin_top)))
        ax = L / 2 - 0.85
        r = self.wheel_r
        for sx in (-1, 1):
            for sy in (-1, 1):
                y_out = sy * (W / 2 - 0.03)
                y_in = sy * (W / 2 - 0.25)
                out.append(((sx * ax - r, min(y_out, y_in), 0.0), (sx * ax + r, max(y_out, y_in), 2 * r)))
        return out

    def mesh(self):
        """(vertices, faces, texcoords): texcoords pick body / glass / tyre in car_texture."""
        mb = MeshBuilder()
        for k, (lo, hi) in enumerate(self.boxes()):
            if k == 0:
                box(mb, lo, hi, uv=BODY_UV)
            elif k == 1:   # cabin: glass all round, painted roof; its floor would hide in the body
                box(mb, lo, hi, bottom=False, uv=GLASS_UV, uv_top=BODY_UV)
            else:
                box(mb, lo, hi, uv=TYRE_UV)
        return mb.build()


_AXES = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
         "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}


@dataclass(frozen=True, eq=False)
class MeshCarModel:
    """A user-supplied mesh in the vehicle frame (footprint centred on the origin, lowest point
    at z = 0), flat-shaded (three vertices per face); painted all over in the slot's colour.
    Under physics it is its bounding box or its convex hull (`collision`)."""
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    collision: str
    length: float
    width: float
    cabin_top: float           # its height (what the layout calls a model's height)

    def boxes(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """[(lo, hi)]: the bounding box (vehicle frame)."""
        lo, hi = self.vertices.min(0), self.vertices.max(0)
        return [(tuple(map(float, lo)), tuple(map(float, hi)))]

    def mesh(self):
        return (self.vertices.copy(), self.faces.copy(),
                np.tile(np.asarray(BODY_UV, float), (len(self.vertices), 1)))


def load_mesh_car(name: str, spec: MeshCar) -> MeshCarModel:
    """Read spec.file with trimesh, scale it and turn it into the vehicle frame."""
    try:
        m = trimesh.load(spec.file, force="mesh")
    except Exception as e:   # trimesh raises many kinds (parse errors, unknown formats)
        raise ConfigError(f"{spec.file}: vehicle {name!r}: cannot be read as a mesh ({e}).") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ConfigError(f"{spec.file}: vehicle {name!r}: the file holds no triangles.")
    fwd, up = np.array(_AXES[spec.forward]), np.array(_AXES[spec.up])
    R = np.stack([fwd, np.cross(up, fwd), up])    # rows: vehicle x, y (left), z in mesh axes
    v = (np.asarray(m.vertices, np.float64) * spec.scale) @ R.T
    lo, hi = v.min(0), v.max(0)
    v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    ext = hi - lo
    if not (0.3 <= ext[0] <= 20.0 and 0.3 <= ext[1] <= 6.0 and 0.3 <= ext[2] <= 6.0):
        raise ConfigError(f"{spec.file}: vehicle {name!r} measures {ext[0]:.3g} x {ext[1]:.3g} x "
                          f"{ext[2]:.3g} m (length x width x height) after scale {spec.scale}; "
                          f"expected a car's size (check 'scale', 'up' and 'forward').")
    tris = v[np.asarray(m.faces)]
    verts = tris.reshape(-1, 3)
    faces = np.arange(len(verts), dtype=np.int32).reshape(-1, 3)
    return MeshCarModel(name, verts, faces, spec.collision, float(ext[0]), float(ext[1]),
                        float(ext[2]))


@functools.lru_cache(maxsize=64)
def car_model(spec: VehicleModel) -> CarModel | MeshCarModel:
    """The runtime model of a vehicle asset (a mesh is read once per process)."""
    if spec.mesh is not None:
        return load_mesh_car(spec.name, spec.mesh)
    p = spec.procedural
    return CarModel(spec.name, p.length, p.width, p.body_z, p.cabin_len, p.cabin_top, p.wheel_r)


def town_vehicle_models(assets: Assets, names=None) -> tuple[tuple, tuple[float, ...]]:
    """(models, weights summing to 1): the models `names` (default: all, in listing order)."""
    specs = [assets.vehicles[n] for n in (assets.vehicles if names is None else names)]
    return tuple(car_model(s) for s in specs), normalised([s.weight for s in specs])


CAR_MODELS, MODEL_P = town_vehicle_models(shipped())
CAR_COLOURS = shipped().car_colours


@dataclass
class VehicleSlot:
    slot_id: int
    kind: str                   # 'parking' or 'lane'
    x: float
    y: float
    yaw: float                  # radians, vehicle forward
    model: int                  # index into CAR_MODELS (the slot identity's model)
    rgb: tuple[float, float, float]
    instance_id: int            # the slot identity's instance id
    T_world_obj: np.ndarray = field(default_factory=lambda: np.eye(4))   # settled pose
    settled: bool = False
    colour: int = 0             # index into CAR_COLOURS (texture car_<colour>)
    car_model: CarModel | MeshCarModel | None = None   # the model (None: CAR_MODELS[model])

    def __post_init__(self):
        if self.car_model is None:
            self.car_model = CAR_MODELS[self.model]

    @property
    def name(self) -> str:
        return f"vehicle_{self.slot_id:04d}"

    def scene_object(self, textured: bool = False) -> SceneObject:
        """This slot's own vehicle (mesh of its model, its colour) at its settled pose."""
        return vehicle_object(self, self, textured)


def footprint(x, y, yaw, model: CarModel, margin: float = 0.0):
    return oriented_rect(x, y, yaw, model.length + 2 * margin, model.width + 2 * margin)


def plan_slots(net: RoadNetwork, parking_lots, obstacles, rng: np.random.Generator,
               max_slots: int, models=CAR_MODELS,
               weights=MODEL_P) -> list[tuple[str, float, float, float, int]]:
    """Candidate (kind, x, y, yaw, model) slots that never overlap each other, buildings or
    trunks (`obstacles`), nor leave the road / lot surface; model indexes `models`, drawn
    with probabilities `weights`."""
    road_in = net.road.buffer(-0.15)
    shapely.prepare(road_in)
    shapely.prepare(obstacles)
    nodes = net.nodes
    deg = net.degree()
    junction = nodes[deg >= 3]
    cands = []

    def along(poly, spacing, kind, jitter):
        seg = np.diff(poly, axis=0)
        sl = np.linalg.norm(seg, axis=1)
        cum = np.concatenate([[0], np.cumsum(sl)])
        s = rng.uniform(4, 4 + spacing[1])
        while s < cum[-1] - 4:
            k = min(np.searchsorted(cum, s, side="right") - 1, len(seg) - 1)
            p = poly[k] + seg[k] * (s - cum[k]) / max(sl[k], 1e-9)
            yaw = float(np.arctan2(seg[k][1], seg[k][0]))
            cands.append((kind, float(p[0]), float(p[1]), yaw, int(rng.choice(len(models), p=weights))))
            s += rng.uniform(*spacing) + (rng.uniform(0, jitter) if jitter else 0.0)

    for lane in net.lanes:
        along(lane.polyline, (16.0, 34.0), "lane", 0.0)
        e = net.edges[lane.edge]
        if e.parking:
            # parking lane on the right of this direction: shift from the lane by the difference
            q = offset_polyline(lane.polyline, e.parking_offset - e.lane_offset)
            along(q, (6.2, 7.0), "parking", 3.0)
    for lot in parking_lots:
        cands += _lot_slots(lot, rng, len(models), weights)
    keep = []
    polys = []
    for kind, x, y, yaw, m in cands:
        model = models[m]
        fp = footprint(x, y, yaw, model, 0.25)
        if kind == "lane":
            if len(junction) and np.min(np.hypot(*(junction - (x, y)).T)) < 16.0:
                continue
            if not road_in.contains(fp):
                continue
        elif kind == "parking" and not any(lot.contains(fp) for lot in parking_lots) \
                and not road_in.contains(fp):
            continue
        if obstacles.intersects(fp.buffer(0.3)):
            continue
        if polys and shapely.intersects(fp, np.array(polys, dtype=object)).any():
            continue
        keep.append((kind, x, y, yaw, m))
        polys.append(fp)
    if len(keep) > max_slots:
        idx = np.sort(rng.choice(len(keep), max_slots, replace=False))
        keep = [keep[i] for i in idx]
    return keep


def _lot_slots(lot, rng, n_models: int, weights):
    """Double rows of perpendicular stalls (2.7 x 5.4 m) with 6 m aisles across a lot."""
    c, u, L, W = _axis(lot)
    n = np.array([-u[1], u[0]])
    out = []
    pitch = 2 * 5.4 + 6.0
    inner = lot.buffer(-0.4)
    for r in np.arange(-W / 2 + 2.9, W / 2 - 2.5, pitch):
        for side, off in ((1.0, 0.0), (-1.0, 5.4)):
            row = r + off
            for a in np.arange(-L / 2 + 1.6, L / 2 - 1.4, 2.7):
                p = c + u * a + n * row
                yaw = float(np.arctan2(n[1], n[0])) + (0.0 if side > 0 else np.pi)
                if inner.contains(shapely.Point(p).buffer(2.2)):
                    out.append(("parking", float(p[0]), float(p[1]), yaw,
                                int(rng.choice(n_models, p=weights))))
    return out


def make_slots(cands, id_base: int, rng, models=CAR_MODELS,
               colours=CAR_COLOURS) -> list[VehicleSlot]:
    slots = []
    for k, (kind, x, y, yaw, m) in enumerate(cands):
        c = int(rng.integers(len(colours)))
        slots.append(VehicleSlot(k, kind, x, y, yaw, m, colours[c], id_base + k, colour=c,
                                 car_model=models[m]))
    return slots


def initial_pose(slot: VehicleSlot, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = yaw_to_R_world_obj(slot.yaw)
    T[:3, 3] = (slot.x, slot.y, z)
    return T


_MESHES: dict[CarModel | MeshCarModel, tuple] = {}


def vehicle_object(identity: VehicleSlot, at: VehicleSlot, textured: bool = False) -> SceneObject:
    """The SceneObject of vehicle `identity` standing in slot `at` (same model); textured
    ones use the scene texture car_<colour> (see car_texture). Its vertices, faces and
    texcoords are the model's shared read-only arrays: copy them before editing."""
    model = identity.car_model
    if model not in _MESHES:
        # one read-only mesh per model, shared by every vehicle of it: a capture has ~100
        # vehicles, and shared arrays also pickle once per sample job (~1 MB -> ~0.1 MB)
        v, f, uv = model.mesh()
        _MESHES[model] = (_read_only(np.asarray(v, np.float64)),
                          _read_only(np.asarray(f, np.int32)),
                          _read_only(np.asarray(uv, np.float64)))
    v, f, uv = _MESHES[model]
    return SceneObject(identity.name, VEHICLE, identity.instance_id, v, f,
                       rgb=identity.rgb, texture=f"car_{identity.colour}" if textured else None,
                       texcoords=uv if textured else None,
                       T_world_obj=at.T_world_obj.copy())


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def satellite_occupancy(slots: list[VehicleSlot], parking_density: float, lane_density: float,
                        rng) -> list[int]:
    """Slot ids occupied (by their own identity) in the satellite capture."""
    occ = []
    for s in slots:
        if not s.settled:
            continue
        p = parking_density if s.kind == "parking" else lane_density
        if rng.random() < p:
            occ.append(s.slot_id)
    return occ


def redraw(slots: list[VehicleSlot], satellite: list[int], rng, probability: float,
           parking_density: float, lane_density: float) -> list[tuple[int, int]]:
    """(identity slot id, slot id it stands in) for a ground capture; see draw_transients."""
    usable = [s for s in slots if s.settled]
    taken: dict[int, int] = {}          # slot -> identity
    movers = []
    for sid in satellite:
        r = rng.random()
        if r >= probability:
            taken[sid] = sid
        elif rng.random() < 0.5:
            movers.append(sid)          # moves to another free slot of its model
        # else: removed
    sat = set(satellite)
    for sid in movers:
        m = slots[sid].model
        free = [s.slot_id for s in usable if s.model == m and s.slot_id not in taken
                and s.slot_id not in sat]
        if free:
            taken[int(free[int(rng.integers(len(free)))])] = sid
    used = set(taken.values())
    for s in usable:                    # newcomers in slots empty in both captures so far
        if s.slot_id in taken or s.slot_id in sat or s.slot_id in used:
            continue
        dens = parking_density if s.kind == "parking" else lane_density
        if rng.random() < probability * dens:
            taken[s.slot_id] = s.slot_id
    return sorted((ident, slot) for slot, ident in taken.items())


def lot_polygons(parcels) -> list:
    return [p.polygon for p in parcels if p.use == "parking"]

