"""Terrain: a piecewise-linear height field on a regular triangle grid, and draping onto it.

Heights live on grid vertices (cell `cell` metres); each cell is split along its
(i, j)-(i+1, j+1) diagonal. `height` is that exact piecewise-linear surface, so polygons cut
along the grid triangles (`drape`) lie exactly on it: roads and sidewalks laid at a constant
offset above it can never z-fight with it, whatever the relief.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import box as sbox

from simworld.town.meshutil import MeshBuilder, ccw

POLYGON_TYPE_ID = int(shapely.GeometryType.POLYGON)


@dataclass
class Terrain:
    x0: float                 # grid origin (south-west corner)
    y0: float
    cell: float
    heights: np.ndarray       # (ny + 1, nx + 1) float64, row j = y0 + j * cell

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape[0] - 1, self.heights.shape[1] - 1

    def height(self, x, y) -> np.ndarray:
        """Terrain z at (x, y) (arrays broadcast); points outside the grid are clamped."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        ny, nx = self.shape
        fx = np.clip((x - self.x0) / self.cell, 0.0, nx)
        fy = np.clip((y - self.y0) / self.cell, 0.0, ny)
        i = np.minimum(np.floor(fx).astype(int), nx - 1)
        j = np.minimum(np.floor(fy).astype(int), ny - 1)
        u, v = fx - i, fy - j
        H = self.heights
        h00, h10, h01, h11 = H[j, i], H[j, i + 1], H[j + 1, i], H[j + 1, i + 1]
        lower = u >= v   # triangle (i,j),(i+1,j),(i+1,j+1)
        za = h00 + u * (h10 - h00) + v * (h11 - h10)
        zb = h00 + v * (h01 - h00) + u * (h11 - h01)
        return np.where(lower, za, zb)

    def grid_triangles(self) -> np.ndarray:
        """(2 * nx * ny, 3, 2) xy triangles of the grid, counter-clockwise."""
        ny, nx = self.shape
        jj, ii = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        x = self.x0 + ii.ravel() * self.cell
        y = self.y0 + jj.ravel() * self.cell
        c = self.cell
        a = np.stack([np.stack([x, y], -1), np.stack([x + c, y], -1), np.stack([x + c, y + c], -1)], 1)
        b = np.stack([np.stack([x, y], -1), np.stack([x + c, y + c], -1), np.stack([x, y + c], -1)], 1)
        return np.concatenate([a, b])

    def mesh(self, uv_scale: float = 0.25):
        """The whole terrain surface: (vertices, faces, texcoords) with uv = xy * uv_scale."""
        t = self.grid_triangles()
        z = self.height(t[..., 0], t[..., 1])
        mb = MeshBuilder()
        mb.add(np.concatenate([t, z[..., None]], -1), t * uv_scale)
        return mb.build()

    def drape(self, geom, dz: float, uv_scale: float = 0.25, tile: int = 8) -> MeshBuilder:
        """Triangles of `geom` (any polygonal shapely geometry) cut along the grid triangles and
        lifted to height(x, y) + dz, so each lies in the plane of one terrain triangle."""
        mb = MeshBuilder()
        if geom.is_empty:
            return mb
        ny, nx = self.shape
        c = self.cell
        # two levels (tiles, then triangles) so no intersection runs against the whole network
        tiles = []
        for tj in range(0, ny, tile):
            for ti in range(0, nx, tile):
                tiles.append(sbox(self.x0 + ti * c, self.y0 + tj * c,
                                  self.x0 + min(ti + tile, nx) * c, self.y0 + min(tj + tile, ny) * c))
        tiles = np.array(tiles, dtype=object)
        shapely.prepare(geom)
        hit = shapely.intersects(geom, tiles)
        tris_all = []
        for t in tiles[hit]:
            piece = shapely.intersection(t, geom)
            if piece.is_empty or piece.area < 1e-8:
                continue
            x0, y0, x1, y1 = t.bounds
            i0, j0 = round((x0 - self.x0) / c), round((y0 - self.y0) / c)
            i1, j1 = round((x1 - self.x0) / c), round((y1 - self.y0) / c)
            # the tile's grid triangles, two per cell (lower-right, then upper-left), cells in
            # row-major order: built in one vectorised call (the same coordinates as a loop)
            jj, ii = np.meshgrid(np.arange(j0, j1), np.arange(i0, i1), indexing="ij")
            x = self.x0 + ii.reshape(-1) * c
            y = self.y0 + jj.reshape(-1) * c
            xc, yc = x + c, y + c
            lower = np.stack([np.stack([x, y], -1), np.stack([xc, y], -1), np.stack([xc, yc], -1)], 1)
            upper = np.stack([np.stack([x, y], -1), np.stack([xc, yc], -1), np.stack([x, yc], -1)], 1)
            gt = shapely.polygons(np.stack([lower, upper], 1).reshape(-1, 3, 2))
            parts = shapely.intersection(gt, piece)
            parts = parts[~shapely.is_empty(parts) & (shapely.area(parts) > 1e-8)]
            if len(parts) == 0:
                continue
            # keep only polygonal parts (intersections may carry stray lines/points); one
            # vectorised pass, in the order of a loop over parts and their parts
            polys = shapely.get_parts(parts)
            polys = polys[(shapely.get_type_id(polys) == POLYGON_TYPE_ID)
                          & (shapely.area(polys) > 1e-8)]
            if len(polys) == 0:
                continue
            tri = shapely.constrained_delaunay_triangles(polys)
            tp = shapely.get_parts(tri)
            if len(tp) == 0:
                continue
            rings = shapely.get_coordinates(shapely.get_exterior_ring(tp)).reshape(len(tp), 4, 2)[:, :3]
            tris_all.append(rings)
        if not tris_all:
            return mb
        t = ccw(np.concatenate(tris_all))
        # lift at the centroid's triangle: every vertex lies in the closed grid triangle of its
        # face, so evaluate each face's plane through its centroid (robust on shared edges)
        z = self._plane_z(t) + dz
        mb.add(np.concatenate([t, z[..., None]], -1), t * uv_scale)
        return mb

    def _plane_z(self, t: np.ndarray) -> np.ndarray:
        """z of the vertices (K, 3, 2) of faces each inside one grid triangle, on that plane."""
        cen = t.mean(axis=1)
        ny, nx = self.shape
        c = self.cell
        fx = np.clip((cen[:, 0] - self.x0) / c, 0, nx - 1e-9)
        fy = np.clip((cen[:, 1] - self.y0) / c, 0, ny - 1e-9)
        i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
        lower = (fx - i) >= (fy - j)
        H = self.heights
        h00, h10, h01, h11 = H[j, i], H[j, i + 1], H[j + 1, i], H[j + 1, i + 1]
        u = (t[..., 0] - (self.x0 + i[:, None] * c)) / c
        v = (t[..., 1] - (self.y0 + j[:, None] * c)) / c
        za = h00[:, None] + u * (h10 - h00)[:, None] + v * (h11 - h10)[:, None]
        zb = h00[:, None] + v * (h01 - h00)[:, None] + u * (h11 - h01)[:, None]
        return np.where(lower[:, None], za, zb)


def make_terrain(bounds, cell: float, relief: float, rng: np.random.Generator) -> Terrain:
    """Gentle relief: a sum of a few long-wavelength waves around z = 0, peak about `relief`."""
    xmin, ymin, xmax, ymax = bounds
    nx = int(np.ceil((xmax - xmin) / cell))
    ny = int(np.ceil((ymax - ymin) / cell))
    xs = xmin + np.arange(nx + 1) * cell
    ys = ymin + np.arange(ny + 1) * cell
    X, Y = np.meshgrid(xs, ys)
    H = np.zeros_like(X)
    k = 4
    for _ in range(k):
        lam = rng.uniform(90.0, 260.0)
        ang = rng.uniform(0, 2 * np.pi)
        ph = rng.uniform(0, 2 * np.pi)
        amp = rng.uniform(0.5, 1.0)
        H += amp * np.sin(2 * np.pi * (np.cos(ang) * X + np.sin(ang) * Y) / lam + ph)
    m = np.abs(H).max()
    H = H / m * relief if m > 0 else H
    H -= H.mean()
    return Terrain(float(xmin), float(ymin), float(cell), H)
