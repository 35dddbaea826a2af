"""Vehicle settling with MuJoCo: every slot's car is dropped a little above its slot onto the
static world (height-field patches of the exact ground surface, buildings near slots) and
simulated until at rest; the settled poses and the model's MJCF come back.

Why patches: a single town-wide height field fine enough for mm-accurate contact (0.25 m)
would put millions of samples into the MJCF; each slot only needs the ground beneath it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from simworld.geometry import yaw_to_R_world_obj
from simworld.town.meshutil import polygon_triangles
from simworld.town.vehicles import MeshCarModel, VehicleSlot, initial_pose

PATCH_RES_M = 0.25
# Collision groups (contype, conaffinity): wheels touch ground and buildings, bodies touch
# buildings only, cars never touch cars (their slots are disjoint) -- fewer pairs, faster steps
GROUND = (1, 2)
BUILDING_GEOM = (1 | 8, 2 | 4)
WHEEL = (2, 1)
BODY = (4, 8)
DROP_M = 0.03


def _yaw_quat(yaw: float) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, yaw_to_R_world_obj(yaw).ravel())
    return q.tolist()


def _patch(spec, name: str, slot: VehicleSlot, ground_height, dz: float, pad: float = 1.0):
    """The height field under one slot: the terrain + `dz`, the offset of the top surface
    (road, developed) over the terrain at the slot centre."""
    m = slot.car_model
    rx, ry = m.length / 2 + pad, m.width / 2 + pad
    ncol = int(np.ceil(2 * rx / PATCH_RES_M)) + 1
    nrow = int(np.ceil(2 * ry / PATCH_RES_M)) + 1
    lx, ly = np.linspace(-rx, rx, ncol), np.linspace(-ry, ry, nrow)
    LX, LY = np.meshgrid(lx, ly)                       # rows along local y (first row = -y)
    R = yaw_to_R_world_obj(slot.yaw)[:2, :2]
    W = np.stack([LX.ravel(), LY.ravel()], 1) @ R.T + (slot.x, slot.y)
    z = ground_height.terrain(W[:, 0], W[:, 1]) + dz
    zmin, zmax = float(z.min()), float(z.max())
    rng_z = max(zmax - zmin, 1e-4)
    hf = spec.add_hfield()
    hf.name = name
    hf.nrow, hf.ncol = nrow, ncol
    hf.size = [rx, ry, rng_z, 0.2]
    hf.userdata = ((z - zmin) / rng_z).astype(np.float32).tolist()
    g = spec.worldbody.add_geom()
    g.contype, g.conaffinity = GROUND
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = name
    g.pos = [slot.x, slot.y, zmin]
    g.quat = _yaw_quat(slot.yaw)
    return float(z.max())


def _building_geoms(spec, buildings, slots) -> None:
    """Buildings within reach of any slot, as convex triangular prisms (mesh geoms)."""
    if not slots:
        return
    xy = np.array([(s.x, s.y) for s in slots])
    for bi, b in enumerate(buildings):
        c = np.asarray(b.footprint.centroid.coords[0])
        r = np.sqrt(b.footprint.area) + 8.0
        if np.min(np.hypot(*(xy - c).T)) > r:
            continue
        for k, t in enumerate(polygon_triangles(b.footprint)):
            verts = np.concatenate([np.c_[t, np.full(3, b.base_z)], np.c_[t, np.full(3, b.eave_z)]])
            mesh = spec.add_mesh()
            mesh.name = f"b{bi}_{k}"
            mesh.uservert = verts.ravel().tolist()
            g = spec.worldbody.add_geom()
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = mesh.name
            g.contype, g.conaffinity = BUILDING_GEOM


def _mesh_car_geom(spec, body, m: MeshCarModel) -> None:
    """A mesh car's collision: its bounding box or convex hull (MuJoCo hulls mesh geoms)
    against buildings, and four spheres inside the box's bottom corners, touching z = 0,
    against the ground -- as the procedural cars' wheels: a box or hull lying flat on a
    height field tipped or slid about one car in five in our tests, the spheres rest."""
    g = body.add_geom()
    lo, hi = (np.asarray(c) for c in m.boxes()[0])
    if m.collision == "hull":
        name = f"car_{m.name}"
        if spec.mesh(name) is None:
            mesh = spec.add_mesh()
            mesh.name = name
            mesh.uservert = m.vertices.ravel().tolist()
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = name
    else:
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = ((hi - lo) / 2).tolist()
        g.pos = ((hi + lo) / 2).tolist()
    g.density = 300.0
    g.contype, g.conaffinity = BODY
    r = min(0.3, 0.25 * (hi[2] - lo[2]), 0.25 * (hi[1] - lo[1]))
    for sx in (-1, 1):
        for sy in (-1, 1):
            f = body.add_geom()
            f.type = mujoco.mjtGeom.mjGEOM_SPHERE
            f.size = [r, 0, 0]
            f.pos = [sx * (hi[0] - lo[0]) / 2 - sx * r, sy * (hi[1] - lo[1]) / 2 - sy * r, lo[2] + r]
            f.density = 900.0
            f.contype, f.conaffinity = WHEEL


def settle(slots: list[VehicleSlot], ground_height, buildings, max_steps: int = 2500,
           vel_tol: float = 2e-3, sleep: bool = True) -> tuple[str, dict]:
    """Settle all slots in place (fills slot.T_world_obj, slot.settled); returns (MJCF, stats).
    sleep: let cars at rest sleep while the others settle (the same poses to < 0.5 mm)."""
    spec = mujoco.MjSpec()
    spec.modelname = "town_vehicles"
    spec.option.timestep = 0.004
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # cars at rest sleep (MuJoCo skips their collisions and solver rows): a car is settled
    # within ~100 of the >= 150 steps, and the resting ones cost ~6 ms a step per town
    # otherwise (poses within 0.1 mm of the always-awake run's; the MJCF is written without it)
    if sleep:
        spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    # the surface under each slot centre continued across its patch: the car's footprint lies
    # inside that one surface, and no curb step next to it can prop a wheel up (all slot
    # centres in one call: the top-surface test is a polygon query)
    cx = np.array([s.x for s in slots], float)
    cy = np.array([s.y for s in slots], float)
    dzs = ground_height(cx, cy) - ground_height.terrain(cx, cy)
    for s, dz in zip(slots, dzs):
        top = _patch(spec, f"ground_{s.slot_id}", s, ground_height, float(dz))
        m = s.car_model
        # lowest wheel-contact drop: start just above the highest ground under the patch
        body = spec.worldbody.add_body()
        body.name = s.name
        T = initial_pose(s, top + DROP_M)
        body.pos = T[:3, 3].tolist()
        body.quat = _yaw_quat(s.yaw)
        body.add_freejoint()
        if isinstance(m, MeshCarModel):
            _mesh_car_geom(spec, body, m)
            continue
        for k, (lo, hi) in enumerate(m.boxes()):
            g = body.add_geom()
            lo, hi = np.asarray(lo), np.asarray(hi)
            if k < 2:   # body and cabin: boxes as drawn
                g.type = mujoco.mjtGeom.mjGEOM_BOX
                g.size = ((hi - lo) / 2).tolist()
                g.pos = ((hi + lo) / 2).tolist()
                g.density = 300.0
                g.contype, g.conaffinity = BODY
            else:       # wheels: a sphere touching z = 0 under the drawn wheel's centre (a
                # sphere-height-field pair makes 1-2 contacts where a box makes ~5: 4x faster)
                r = (hi[2] - lo[2]) / 2
                g.type = mujoco.mjtGeom.mjGEOM_SPHERE
                g.size = [r, 0, 0]
                g.pos = [(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, r]
                g.density = 900.0
                g.contype, g.conaffinity = WHEEL
    _building_geoms(spec, buildings, slots)
    model = spec.compile()
    data = mujoco.MjData(model)
    steps = 0
    if slots:
        while steps < max_steps:
            for _ in range(50):
                mujoco.mj_step(model, data)
            steps += 50
            if steps >= 150 and np.abs(data.qvel).max() < vel_tol:
                break
    qpos = data.qpos.reshape(-1, 7) if slots else np.zeros((0, 7))
    mat = np.zeros(9)
    for s, q in zip(slots, qpos):
        mujoco.mju_quat2Mat(mat, q[3:])
        T = np.eye(4)
        T[:3, :3] = mat.reshape(3, 3)
        T[:3, 3] = q[:3]
        drift = np.hypot(q[0] - s.x, q[1] - s.y)
        s.T_world_obj = T
        s.settled = bool(T[2, 2] > 0.97 and drift < 0.5)
    # write the settled state into the spec, so the MJCF starts at rest where it ended (and
    # simulates with MuJoCo's defaults: sleeping was only for the settling)
    spec.option.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    for s, q in zip(slots, qpos):
        b = spec.body(s.name)
        b.pos = q[:3].tolist()
        b.quat = q[3:].tolist()
    stats = {"steps": steps, "max_vel": float(np.abs(data.qvel).max()) if slots else 0.0,
             "n_bodies": len(slots)}
    return spec.to_xml(), stats
