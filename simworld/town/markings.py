"""Road markings through texcoords: each road face is mapped onto its nearest street's
(along, across) frame, so a marking texture (edge lines, dashed centre line) follows every
street of the one unioned road mesh; faces at junctions, turnarounds and on narrow lanes map
to a plain asphalt texel.

Texture "road" (H=128 across the street, W=64 along it): one tile is DASH_PERIOD_M along;
across, v = 0.5 + d / width (d: signed distance from the centre line), so the edge lines sit
at the kerbs whatever the width.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LineString

from simworld.town.roads import RoadNetwork
from simworld.town.textures import RECIPES, _rgb8, noise_texture

DASH_PERIOD_M = 6.0       # dash 3 m, gap 3 m
PLAIN_UV = (0.5, 0.25)
MIN_MARKED_WIDTH = 6.5


def road_texture(base, rng: np.random.Generator) -> np.ndarray:
    """(128, 64, 3): asphalt noise, white edge lines near v = 0.03 / 0.97, dashed centre."""
    img = np.concatenate([noise_texture(base, rng, RECIPES.road_noise),
                          noise_texture(base, rng, RECIPES.road_noise)], 0)
    white = _rgb8((0.85, 0.85, 0.82))
    H, W = img.shape[:2]
    row = lambda v: int(round((1 - v) * H))  # noqa: E731  (v = 0 is the bottom row)
    for v in (0.035, 0.965):
        r = row(v)
        img[r - 1:r + 1] = white
    r = row(0.5)
    img[r - 1:r + 1, : W // 2] = white
    return img


def road_texcoords(tris: np.ndarray, net: RoadNetwork) -> np.ndarray:
    """(K, 3, 2) texcoords for road triangles (K, 3, 2) xy."""
    uv = np.empty(tris.shape[:2] + (2,))
    uv[:] = PLAIN_UV
    if len(tris) == 0 or not net.edges:
        return uv
    lines = np.array([LineString(e.polyline) for e in net.edges], dtype=object)
    width = np.array([e.width for e in net.edges])
    cen = tris.mean(axis=1)
    tree = shapely.STRtree(lines)
    cpts = shapely.points(cen)
    nearest = tree.nearest(cpts)
    # plain at junctions (degree >= 3 nodes) and turnarounds: no markings through crossings
    deg = net.degree()
    plain = np.zeros(len(tris), bool)
    reach = np.zeros(len(net.nodes))
    for e in net.edges:
        reach[e.u] = max(reach[e.u], e.width / 2 + 2.0)
        reach[e.v] = max(reach[e.v], e.width / 2 + 2.0)
    for k in np.flatnonzero(deg >= 3):
        plain |= np.hypot(*(cen - net.nodes[k]).T) < reach[k]
    for x, y, r in net.turnarounds:
        plain |= np.hypot(cen[:, 0] - x, cen[:, 1] - y) < r + 3.0
    plain |= width[nearest] < MIN_MARKED_WIDTH
    idx = np.flatnonzero(~plain)
    if len(idx) == 0:
        return uv
    ln = np.repeat(lines[nearest[idx]], 3)
    p = tris[idx].reshape(-1, 2)
    pts = shapely.points(p)
    s = shapely.line_locate_point(ln, pts)
    L = shapely.length(ln)
    a = shapely.get_coordinates(shapely.line_interpolate_point(ln, np.clip(s - 0.05, 0, L)))
    b = shapely.get_coordinates(shapely.line_interpolate_point(ln, np.clip(s + 0.05, 0, L)))
    on = shapely.get_coordinates(shapely.line_interpolate_point(ln, s))
    t = b - a
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    d = (p - on)
    left = t[:, 0] * d[:, 1] - t[:, 1] * d[:, 0]              # signed, positive to the left
    w = np.repeat(width[nearest[idx]], 3)
    v = np.clip(0.5 + left / w, 0.005, 0.995)
    uv[idx] = np.stack([s / DASH_PERIOD_M, v], 1).reshape(-1, 3, 2)
    # a face straddling the end of its line (s clamped) would smear: make those plain
    ends = (s.reshape(-1, 3) <= 1e-9) | (s.reshape(-1, 3) >= L.reshape(-1, 3) - 1e-9)
    uv[idx[ends.any(axis=1)]] = PLAIN_UV
    return uv
