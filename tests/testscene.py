"""A small hand-made Scene for render tests and the benchmark fallback (no town needed).

Ground planes at different heights (terrain, road, raised sidewalk), a sloped terrain ramp,
box buildings (one textured), trees (box trunk + cone crown), vehicles (boxes, transient).
Coplanar overlaps are avoided (notes/rendering.md: draw order of coplanar faces varies).
"""

from __future__ import annotations

import numpy as np

from simworld.classes import BUILDING, DEVELOPED, ROAD, TERRAIN, TREE, VEHICLE
from simworld.scene import Scene, SceneObject

_BOX_FACES = [  # (normal axis, sign) -> 4 corners of the unit cube face, CCW from outside
    [(0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)],  # bottom (-z)
    [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)],  # top (+z)
    [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)],  # -y
    [(1, 1, 0), (0, 1, 0), (0, 1, 1), (1, 1, 1)],  # +y
    [(0, 1, 0), (0, 0, 0), (0, 0, 1), (0, 1, 1)],  # -x
    [(1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)],  # +x
]


def box_mesh(lo, hi):
    """Flat-shaded box: (vertices (24, 3), faces (12, 3), texcoords (24, 2))."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v, f, tc = [], [], []
    for quad in _BOX_FACES:
        base = len(v)
        for c in quad:
            v.append(lo + (hi - lo) * np.asarray(c, float))
        tc += [(0, 0), (1, 0), (1, 1), (0, 1)]
        f += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(v), np.array(f, np.int32), np.array(tc, float)


def quad_mesh(corners):
    """Two triangles over 4 corners given CCW seen from above: (vertices, faces, texcoords)."""
    v = np.asarray(corners, float)
    return v, np.array([(0, 1, 2), (0, 2, 3)], np.int32), np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)


def cone_mesh(center, radius, z0, z1, n=12):
    """Flat-shaded cone with base disc: (vertices, faces)."""
    cx, cy = center
    a = np.linspace(0, 2 * np.pi, n + 1)
    v, f = [], []
    for k in range(n):
        p0 = (cx + radius * np.cos(a[k]), cy + radius * np.sin(a[k]), z0)
        p1 = (cx + radius * np.cos(a[k + 1]), cy + radius * np.sin(a[k + 1]), z0)
        b = len(v)
        v += [p0, p1, (cx, cy, z1)]
        f.append((b, b + 1, b + 2))
        b = len(v)
        v += [(cx, cy, z0), p1, p0]
        f.append((b, b + 1, b + 2))
    return np.array(v), np.array(f, np.int32)


def checker_texture(n=64, cells=8):
    ij = np.add.outer(np.arange(n) // (n // cells), np.arange(n) // (n // cells)) % 2
    img = np.zeros((n, n, 3), np.uint8)
    img[ij == 0] = (200, 60, 40)
    img[ij == 1] = (240, 230, 210)
    img[: n // 8, : n // 8] = (20, 20, 200)  # asymmetric mark: orientation is checkable
    return img


def vehicle_T(x, y, yaw):
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, 0.0)
    return T


def make_test_scene(n_extra_buildings: int = 0, seed: int = 0) -> Scene:
    objs: list[SceneObject] = []
    iid = [0]

    def add(name, cls, v, f, rgb, tex=None, tc=None, T=None):
        iid[0] += 1
        objs.append(SceneObject(name, cls, iid[0], v, f, rgb, tex, tc if tex else None,
                                np.eye(4) if T is None else T))

    # terrain: big ground plane split so the ramp and raised sidewalk do not overlap it coplanar
    add("terrain_w", TERRAIN, *quad_mesh([(-60, -60, 0), (-4, -60, 0), (-4, 60, 0), (-60, 60, 0)])[:2], (0.3, 0.5, 0.2))
    add("road", ROAD, *quad_mesh([(-4, -60, 0.02), (4, -60, 0.02), (4, 60, 0.02), (-4, 60, 0.02)])[:2], (0.2, 0.2, 0.22))
    add("sidewalk", DEVELOPED, *box_mesh((4, -60, -0.5), (7, 60, 0.15))[:2], (0.6, 0.6, 0.58))
    add("terrain_e", TERRAIN, *quad_mesh([(7, -60, 0.1), (60, -60, 0.1), (60, 20, 0.1), (7, 20, 0.1)])[:2], (0.35, 0.55, 0.25))
    # sloped ramp: rises 6 m over 40 m northwards
    add("ramp", TERRAIN, *quad_mesh([(7, 20, 0.1), (60, 20, 0.1), (60, 60, 6.1), (7, 60, 6.1)])[:2], (0.4, 0.5, 0.3))
    # buildings
    add("bldg_a", BUILDING, *box_mesh((10, -20, 0), (20, -8, 12))[:2], (0.7, 0.65, 0.6))
    add("bldg_b", BUILDING, *box_mesh((-20, 5, 0), (-8, 15, 25))[:2], (0.55, 0.55, 0.65))
    v, f, tc = box_mesh((-25, -30, 0), (-12, -18, 8))
    add("bldg_tex", BUILDING, v, f, (1, 1, 1), "checker", tc)
    add("bldg_c", BUILDING, *box_mesh((12, 5, 0), (18, 12, 5))[:2], (0.8, 0.5, 0.4))
    rs = np.random.default_rng(seed)
    for k in range(n_extra_buildings):
        x, y = rs.uniform(-55, -25), rs.uniform(-55, 55)
        w, d, h = rs.uniform(2, 5), rs.uniform(2, 5), rs.uniform(3, 20)
        add(f"bldg_x{k}", BUILDING, *box_mesh((x, y, 0), (x + w, y + d, h))[:2], (0.6, 0.6, 0.6))
    # trees
    for k, (x, y) in enumerate([(-6.5, -5), (-6.5, 10), (9, -30), (25, 0), (-10, 30)]):
        add(f"trunk{k}", TREE, *box_mesh((x - 0.2, y - 0.2, 0), (x + 0.2, y + 0.2, 2.5))[:2], (0.35, 0.25, 0.15))
        add(f"crown{k}", TREE, *cone_mesh((x, y), 2.0, 2.0, 7.0), (0.15, 0.45, 0.15))
    # vehicles: boxes in their own frame, placed by T_world_obj (transient)
    for k, (x, y, yaw) in enumerate([(-2, 3, 0.3), (2, -12, 1.5), (-2, 25, -0.2)]):
        add(f"car{k}", VEHICLE, *box_mesh((-2.2, -0.9, 0.3), (2.2, 0.9, 1.6))[:2], (0.7, 0.1, 0.1),
            T=vehicle_T(x, y, yaw))
    # a small floating marker cube at MARKER_XYZ, for projection checks
    mx, my, mz = MARKER_XYZ
    h = MARKER_HALF
    add("marker", DEVELOPED, *box_mesh((mx - h, my - h, mz - h), (mx + h, my + h, mz + h))[:2], (1, 1, 0))
    return Scene(objs, {"checker": checker_texture()}, (-60.0, -60.0, 60.0, 60.0))


MARKER_XYZ = (1.0, -15.0, 3.0)
MARKER_HALF = 0.25
