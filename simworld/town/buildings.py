"""Buildings extruded from parcel footprints: height distribution, flat / gable / hip roofs,
facade texcoords tiled by metres (one texture bay per BAY_M, one floor per floor_m)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from simworld.town.meshutil import MeshBuilder, oriented_rect, polygon_triangles, polygons_of
from simworld.town.parcels import Parcel, _axis
from simworld.town.styles import Style
from simworld.town.terrain import Terrain
from simworld.town.textures import BAY_M, ROOF_UV


@dataclass
class Building:
    footprint: Polygon     # counter-clockwise exterior, no holes
    height: float          # wall height above the highest ground under it
    roof: str              # 'flat', 'gable', 'hip'
    floors: int
    facade: int            # index into the style's facade textures / wall palette
    base_z: float = 0.0    # bottom of the walls (below ground)
    eave_z: float = 0.0    # top of the walls
    top_z: float = 0.0     # highest point


def plan_buildings(parcels: list[Parcel], style: Style, height_scale: float,
                   rng: np.random.Generator) -> list[Building]:
    out = []
    for p in parcels:
        if p.use != "lot":
            continue
        b = _footprint(p.polygon, style, rng)
        if b is None:
            continue
        fp, rect = b
        lo, hi = style.floors
        if hi - lo >= 4:   # tall styles: most buildings low, a few towers
            floors = lo + int(np.floor((hi - lo + 1) * rng.beta(1.3, 3.0)))
        else:
            floors = int(rng.integers(lo, hi + 1))
        pitched = rect and rng.random() < style.p_pitched
        roof = ("gable" if rng.random() < 0.65 else "hip") if pitched else "flat"
        h = floors * style.floor_m * height_scale + (0.0 if pitched else 0.4)
        out.append(Building(fp, float(h), roof, floors, int(rng.integers(len(style.wall_palette)))))
    return out


def _footprint(parcel: Polygon, style: Style, rng):
    """(footprint, is_rectangle) inside the parcel minus a setback, or None."""
    setback = rng.uniform(*style.setback_m)
    inner = parcel.buffer(-setback, join_style="mitre")
    inner = max(polygons_of(inner), key=lambda g: g.area, default=None)
    if inner is None or inner.area < 30:
        return None
    if style.outline_p > 0 and rng.random() < style.outline_p:   # block-filling outline
        fp = inner.simplify(0.3)
        fp = max(polygons_of(fp), key=lambda g: g.area, default=None)
        if fp is not None and fp.area >= 30 and fp.is_valid:
            return orient(Polygon(fp.exterior.coords), 1), False
    c, u, L, W = _axis(inner)
    area = rng.uniform(*style.coverage) * parcel.area
    aspect = rng.uniform(1.15, 1.8)
    long_ = min(np.sqrt(area * aspect), 0.92 * L)
    short = min(area / max(long_, 1e-6), 0.92 * W)
    if style.max_footprint_m is not None:
        long_, short = min(long_, style.max_footprint_m[0]), min(short, style.max_footprint_m[1])
    yaw = float(np.arctan2(u[1], u[0]))
    centre = np.asarray(inner.centroid.coords[0])
    for _ in range(6):
        if long_ < 6 or short < 5:
            return None
        r = oriented_rect(centre[0], centre[1], yaw, long_, short)
        if inner.contains(r):
            return orient(r, 1), True
        # slide towards the pole of the parcel, then shrink
        centre = 0.5 * centre + 0.5 * np.asarray(shapely.maximum_inscribed_circle(inner, 0.5).coords[0])
        long_, short = long_ * 0.88, short * 0.88
    return None


def ground_range(fp: Polygon, terrain: Terrain) -> tuple[float, float]:
    """Min and max terrain z under a footprint (its vertices and the grid vertices inside)."""
    xy = np.asarray(fp.exterior.coords)
    x0, y0, x1, y1 = fp.bounds
    c = terrain.cell
    gx = terrain.x0 + c * np.arange(np.ceil((x0 - terrain.x0) / c), np.floor((x1 - terrain.x0) / c) + 1)
    gy = terrain.y0 + c * np.arange(np.ceil((y0 - terrain.y0) / c), np.floor((y1 - terrain.y0) / c) + 1)
    pts = [xy]
    if len(gx) and len(gy):
        G = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
        pts.append(G[shapely.contains_xy(fp, G[:, 0], G[:, 1])])
    P = np.concatenate(pts)
    z = terrain.height(P[:, 0], P[:, 1])
    return float(z.min()), float(z.max())


def building_mesh(b: Building, terrain: Terrain, floor_m: float, pitch: float):
    """(vertices, faces, texcoords) in world coordinates; fills b.base_z / eave_z / top_z."""
    zmin, zmax = ground_range(b.footprint, terrain)
    z0, z1 = zmin - 0.3, zmax + b.height
    b.base_z, b.eave_z, b.top_z = z0, z1, z1
    mb = MeshBuilder()
    ring = np.asarray(b.footprint.exterior.coords)[:-1]
    s = 0.0
    v0, v1 = (z0 - zmax) / floor_m, (z1 - zmax) / floor_m
    for k in range(len(ring)):
        p, q = ring[k], ring[(k + 1) % len(ring)]
        L = float(np.linalg.norm(q - p))
        u0, u1 = s / BAY_M, (s + L) / BAY_M
        mb.add_quad([*p, z0], [*q, z0], [*q, z1], [*p, z1],
                    uv=[(u0, v0), (u1, v0), (u1, v1), (u0, v1)])
        s += L
    roof_uv = lambda n: np.tile(ROOF_UV, (n, 3, 1))  # noqa: E731
    if b.roof == "flat":
        t = polygon_triangles(b.footprint)
        mb.add(np.concatenate([t, np.full(t.shape[:2] + (1,), z1)], -1), roof_uv(len(t)))
        return mb.build()
    a, bb, c, d = ring[:4]
    if np.linalg.norm(bb - a) < np.linalg.norm(c - bb):      # make a-b a long side
        a, bb, c, d = bb, c, d, a
    W = float(np.linalg.norm(c - bb))
    L = float(np.linalg.norm(bb - a))
    rise = pitch * W / 2
    u = (bb - a) / L
    ra, rb = (d + a) / 2, (bb + c) / 2
    inset = min(W / 2, L / 2 - 0.5) if b.roof == "hip" else 0.0
    ra, rb = ra + u * inset, rb - u * inset
    zt = z1 + rise
    b.top_z = zt
    A, B, C, D = (np.array([*x, z1]) for x in (a, bb, c, d))
    RA, RB = np.array([*ra, zt]), np.array([*rb, zt])
    mb.add_quad(A, B, RB, RA, uv=[ROOF_UV] * 4)
    mb.add_quad(C, D, RA, RB, uv=[ROOF_UV] * 4)
    if b.roof == "hip":
        mb.add(np.array([[B, C, RB], [D, A, RA]]), roof_uv(2))
    else:   # gable ends are wall: facade texture continues up
        vt = (zt - zmax) / floor_m
        for P, Q, R in ((B, C, RB), (D, A, RA)):
            mb.add(np.array([[P, Q, R]]), np.array([[(0, v1), (W / BAY_M, v1), (W / 2 / BAY_M, vt)]]))
    return mb.build()
