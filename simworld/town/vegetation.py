"""Trees: along streets, in parks and in yards; a hexagonal trunk plus a low-poly crown
(squashed icosahedron for broadleaf, cone for conifers). Crowns never touch buildings, other
crowns, or the space a vehicle may occupy (crown bottom above 2.6 m). Tree kinds (sizes, crown
shape, colour) are data: assets/trees/<kind>.yaml, mixed per style by `Style.tree_mix`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Point

from simworld.assets import Style, TreeKind, shipped
from simworld.town.meshutil import MeshBuilder, polygons_of

CROWN_CLEARANCE_M = 2.6   # no crown below this height above ground (vehicles are < 2 m)
TREE_KINDS: dict[str, TreeKind] = shipped().trees


@dataclass
class Tree:
    x: float
    y: float
    trunk_r: float
    trunk_h: float        # trunk height above ground (it goes on into the crown)
    crown_r: float        # horizontal crown radius
    crown_h: float        # vertical crown extent
    conifer: bool         # cone crown (else icosahedron)
    z: float = 0.0        # ground z at the trunk
    kind: str = ""        # its TreeKind's name


def _poisson(region, spacing: float, n_max: int, rng):
    """Dart throwing inside `region` with min distance `spacing`."""
    pts = []
    if region.is_empty or n_max <= 0:
        return pts
    x0, y0, x1, y1 = region.bounds
    shapely.prepare(region)
    tries = n_max * 12
    cand = np.stack([rng.uniform(x0, x1, tries), rng.uniform(y0, y1, tries)], 1)
    inside = shapely.contains_xy(region, cand[:, 0], cand[:, 1])
    for (x, y), ok in zip(cand, inside):
        if len(pts) >= n_max:
            break
        if ok and all((x - a) ** 2 + (y - b) ** 2 > spacing ** 2 for a, b in pts):
            pts.append((float(x), float(y)))
    return pts


def pick_kind(mix: dict[str, float], u: float) -> str:
    """The first kind of `mix` whose running share exceeds the uniform draw `u`."""
    names = list(mix)
    acc = 0.0
    for name in names[:-1]:
        acc += mix[name]
        if u < acc:
            return name
    return names[-1]


def plan_trees(style: Style, density: float, street, road, parks, yards, crown_blocked,
               trunk_blocked, rng, kinds: dict[str, TreeKind] = TREE_KINDS) -> list[Tree]:
    """street: road ∪ sidewalk ∪ plazas (street trees line its edge); parks / yards: areas for
    park / yard trees; crown_blocked: what a crown must clear (buildings); trunk_blocked:
    where no trunk may stand (roads, parking, a margin around buildings). Crowns may overhang
    roads and sidewalks: they start above CROWN_CLEARANCE_M, higher than any vehicle."""
    trees: list[Tree] = []
    if density <= 0:
        return trees
    placed = []     # (x, y, crown_r)
    shapely.prepare(crown_blocked)
    shapely.prepare(trunk_blocked)

    def try_add(x, y, big: bool) -> None:
        kind = kinds[pick_kind(style.tree_mix, rng.random())]
        cr = rng.uniform(*kind.crown_r_big_m) if big else rng.uniform(*kind.crown_r_m)
        if kind.crown_scale != 1.0:
            cr *= kind.crown_scale
        if trunk_blocked.distance(Point(x, y)) < 0.6 or crown_blocked.distance(Point(x, y)) < cr + 0.4:
            return
        for a, b, r in placed:
            if (x - a) ** 2 + (y - b) ** 2 < (cr + r + 0.3) ** 2:
                return
        th = rng.uniform(CROWN_CLEARANCE_M + kind.trunk_h_m[0], CROWN_CLEARANCE_M + kind.trunk_h_m[1])
        ch = rng.uniform(*kind.crown_h_per_r) * cr
        trees.append(Tree(float(x), float(y), float(rng.uniform(*kind.trunk_r_m)), float(th), float(cr),
                          float(ch), kind.crown == "cone", kind=kind.name))
        placed.append((x, y, cr))

    # street trees: on the verge just outside the sidewalk (or road edge), at a spacing
    if style.street_tree_m > 0:
        # wide sidewalks (downtown) carry their trees 1.2 m from the kerb, else the verge
        verge = (road.buffer(1.2, quad_segs=2) if style.sidewalk_m >= 3.0
                 else street.buffer(1.0, quad_segs=2)).boundary
        for line in shapely.get_parts(verge):
            if line.geom_type != "LineString":
                continue
            L = line.length
            step = style.street_tree_m / density
            s = rng.uniform(0, step)
            while s < L:
                p = line.interpolate(s)
                if rng.random() < 0.8:
                    try_add(p.x, p.y, False)
                s += step * rng.uniform(0.8, 1.25)
    for poly in polygons_of(parks):
        n = int(poly.area / style.park_tree_m2 * density)
        for x, y in _poisson(poly.buffer(-1.5), 4.0, n, rng):
            try_add(x, y, True)
    for poly in polygons_of(yards):
        if rng.random() < min(1.0, style.yard_tree_p * density):
            for x, y in _poisson(poly.buffer(-2.0), 5.0, 1 + int(rng.random() < 0.3), rng):
                try_add(x, y, True)
    return trees


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return v, f


_ICO = _icosahedron()


def tree_mesh(t: Tree, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, texcoords) in the tree's frame (origin at the trunk foot, z up)."""
    mb = MeshBuilder()
    n = 6
    a = 2 * np.pi * np.arange(n + 1) / n
    ring = np.stack([np.cos(a), np.sin(a)], 1) * t.trunk_r
    z0, crown_bottom = -0.4, t.trunk_h
    z1 = crown_bottom + 0.35 * t.crown_h      # trunk ends inside the crown
    for k in range(n):
        p, q = ring[k], ring[k + 1]
        mb.add_quad([*p, z0], [*q, z0], [*q, z1], [*p, z1])
    if t.conifer:
        m = 8
        b = 2 * np.pi * (np.arange(m + 1) + rng.uniform()) / m
        base = np.stack([np.cos(b), np.sin(b)], 1) * t.crown_r
        apex = np.array([0, 0, crown_bottom + t.crown_h])
        for k in range(m):
            p, q = np.array([*base[k], crown_bottom]), np.array([*base[k + 1], crown_bottom])
            mb.add(np.array([[p, q, apex]]))
            mb.add(np.array([[np.array([0, 0, crown_bottom]), q, p]]))
    else:
        v, f = _ICO
        c = rng.uniform(0, 2 * np.pi)
        R = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
        vv = (v @ R.T) * np.array([t.crown_r, t.crown_r, t.crown_h / 2])
        vv = vv * rng.uniform(0.88, 1.0, (len(vv), 1))   # lumpy crowns, never wider than crown_r
        vv[:, 2] += crown_bottom - vv[:, 2].min()
        mb.add(vv[f])
    return mb.build()
