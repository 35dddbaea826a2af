"""Blocks (land between streets) split into parcels, each given a use: building lot, park or
parking lot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry import box as sbox

from simworld.town.meshutil import polygons_of
from simworld.town.styles import Style


@dataclass
class Parcel:
    id: int
    polygon: Polygon
    use: str            # 'lot' (building), 'park', 'parking'
    frontage: bool      # touches a street (sidewalk / road) edge


def _axis(poly: Polygon) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centre, unit long axis, long and short side of the minimum rotated rectangle."""
    r = np.asarray(poly.minimum_rotated_rectangle.exterior.coords)[:4]
    e0, e1 = r[1] - r[0], r[2] - r[1]
    l0, l1 = np.linalg.norm(e0), np.linalg.norm(e1)
    c = r.mean(axis=0)
    if l0 >= l1:
        return c, e0 / max(l0, 1e-12), l0, l1
    return c, e1 / max(l1, 1e-12), l1, l0


def split_polygon(poly: Polygon, target: float, rng, min_side: float = 8.0) -> list[Polygon]:
    """Recursively cut across the long axis (at 40-60 %) until parts are near `target` m^2."""
    if poly.area <= target * 1.4:
        return [poly]
    c, u, L, W = _axis(poly)
    if L < 2 * min_side:
        return [poly]
    t = rng.uniform(0.4, 0.6)
    m = c + u * (t - 0.5) * L
    n = np.array([-u[1], u[0]])
    big = 4 * (L + W)
    half_a = Polygon([m + n * big, m + n * big + u * big, m - n * big + u * big, m - n * big])
    half_b = Polygon([m + n * big, m + n * big - u * big, m - n * big - u * big, m - n * big])
    out = []
    for half in (half_a, half_b):
        for part in polygons_of(poly.intersection(half)):
            if part.area > 1.0:
                out += split_polygon(part, target, rng, min_side)
    return out


def make_parcels(S: float, street, style: Style, rng: np.random.Generator) -> list[Parcel]:
    """`street`: union of road, sidewalk and plazas; parcels cover the rest of the town."""
    land = shapely.difference(sbox(-S / 2, -S / 2, S / 2, S / 2), street, grid_size=1e-4)
    blocks = sorted(polygons_of(land), key=lambda p: (round(p.centroid.y, 3), round(p.centroid.x, 3)))
    edge = street.boundary
    parcels = []
    for b in blocks:
        if b.area < 60.0:
            continue
        # whole blocks become parks or parking now and then
        r = rng.random()
        if b.area < 6000 and r < style.p_park * 0.7:
            parts, uses = [b], ["park"]
        else:
            parts = split_polygon(b, rng.uniform(*style.parcel_m2), rng)
            uses = []
            for p in parts:
                q = rng.random()
                uses.append("park" if q < style.p_park * 0.5 else
                            "parking" if q < style.p_park * 0.5 + style.p_parking else "lot")
        for p, u in zip(parts, uses):
            p = shapely.set_precision(p, 1e-4)   # cuts stay on the overlay grid
            if p.is_empty or p.geom_type != "Polygon":
                for q in polygons_of(p):
                    parcels.append(Parcel(len(parcels), q, u, bool(q.distance(edge) < 0.05)))
                continue
            parcels.append(Parcel(len(parcels), p, u, bool(p.distance(edge) < 0.05)))
    return parcels
