"""Small mesh builders shared by the town modules (flat-shaded: every face owns its vertices).

All builders return (vertices (N, 3) float64, faces (M, 3) int32, texcoords (N, 2) float64)
with counter-clockwise faces seen from outside.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon


@dataclass
class MeshBuilder:
    """Accumulates flat-shaded triangles; `tris` (K, 3, 3) and `uv` (K, 3, 2)."""
    tris: list = field(default_factory=list)
    uvs: list = field(default_factory=list)

    def add(self, tris: np.ndarray, uv: np.ndarray | None = None) -> None:
        tris = np.asarray(tris, np.float64).reshape(-1, 3, 3)
        if len(tris) == 0:
            return
        self.tris.append(tris)
        self.uvs.append(np.zeros((len(tris), 3, 2)) if uv is None else np.asarray(uv, float).reshape(-1, 3, 2))

    def add_quad(self, a, b, c, d, uv=None) -> None:
        """Planar quad a-b-c-d, counter-clockwise seen from outside."""
        q = np.array([[a, b, c], [a, c, d]], float)
        u = None if uv is None else np.array([[uv[0], uv[1], uv[2]], [uv[0], uv[2], uv[3]]], float)
        self.add(q, u)

    def build(self):
        if not self.tris:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 2))
        t = np.concatenate(self.tris)
        u = np.concatenate(self.uvs)
        v = t.reshape(-1, 3)
        f = np.arange(len(v), dtype=np.int32).reshape(-1, 3)
        return v, f, u.reshape(-1, 2)


def polygon_triangles(poly) -> np.ndarray:
    """Constrained triangulation of a (Multi)Polygon with holes: (K, 3, 2), counter-clockwise."""
    if poly.is_empty:
        return np.zeros((0, 3, 2))
    tri = shapely.constrained_delaunay_triangles(poly)
    parts = shapely.get_parts(tri)
    if len(parts) == 0:
        return np.zeros((0, 3, 2))
    rings = shapely.get_coordinates(shapely.get_exterior_ring(parts)).reshape(len(parts), 4, 2)[:, :3]
    return ccw(rings)


def ccw(t: np.ndarray) -> np.ndarray:
    """Reorder 2-D triangles (K, 3, 2) to counter-clockwise; drop degenerate ones."""
    a = ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
         - (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 0] - t[:, 0, 0]))
    t = t[np.abs(a) > 1e-9].copy()
    a = a[np.abs(a) > 1e-9]
    flip = a < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    return t


def box(builder: MeshBuilder, lo, hi, bottom: bool = True, uv=None, uv_top=None) -> None:
    """Axis-aligned box [lo, hi] (object frame); `uv` one texcoord for all its vertices
    (`uv_top` for the top face's, if given)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    p = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    quads = [(4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    if bottom:
        quads.append((0, 3, 2, 1))
    for k, q in enumerate(quads):
        t = uv_top if (k == 0 and uv_top is not None) else uv
        builder.add_quad(*p[list(q)], uv=None if t is None else [t] * 4)


def oriented_rect(cx: float, cy: float, yaw: float, length: float, width: float) -> Polygon:
    """Rectangle centred at (cx, cy), long side `length` along yaw (radians)."""
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = length / 2, width / 2
    pts = [(cx + c * dx - s * dy, cy + s * dx + c * dy)
           for dx, dy in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))]
    return Polygon(pts)


def polygons_of(geom) -> list[Polygon]:
    """The non-empty Polygon parts of any geometry, in a stable order."""
    out = [g for g in shapely.get_parts(geom) if g.geom_type == "Polygon" and not g.is_empty]
    sub = []
    for g in shapely.get_parts(geom):
        if g.geom_type in ("GeometryCollection", "MultiPolygon"):
            sub.extend(polygons_of(g))
    return out + sub
