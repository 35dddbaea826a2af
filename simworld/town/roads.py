"""Road networks: a jittered grid (with arterials, removed edges, cul-de-sacs) or a radial
village graph (central green, curved spokes and rings, dead-end lanes); their unioned road,
sidewalk and plaza polygons; and lane centre lines for driving.

Right-hand traffic: a lane runs along its edge's direction, offset to the right.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import box as sbox

from simworld.town.styles import Style

GRID = 1e-4              # metres: precision grid of all area overlays
PARKING_LANE_M = 2.4      # width of a parking lane on wide roads
MIN_PARKING_WIDTH = 11.0  # roads at least this wide get a parking lane on each side


@dataclass
class RoadEdge:
    id: int
    u: int
    v: int
    width: float
    polyline: np.ndarray      # (N, 2) from node u to node v
    main: bool = False

    @property
    def parking(self) -> bool:
        return self.width >= MIN_PARKING_WIDTH

    @property
    def lane_offset(self) -> float:
        """Distance from the centre line to each travel lane's centre."""
        half = self.width / 2 - (PARKING_LANE_M if self.parking else 0.0)
        return half / 2

    @property
    def parking_offset(self) -> float:
        return self.width / 2 - PARKING_LANE_M / 2


@dataclass
class Lane:
    id: int
    edge: int
    start: int                # node ids
    end: int
    polyline: np.ndarray      # (N, 2) lane centre, in driving direction


@dataclass
class RoadNetwork:
    nodes: np.ndarray                        # (K, 2)
    edges: list[RoadEdge]
    road: object                             # shapely (Multi)Polygon, union of all carriageways
    sidewalk: object                         # shapely, sidewalks (developed), disjoint from road
    plazas: object                           # shapely, plazas (developed), disjoint from road
    turnarounds: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, r
    lanes: list[Lane] = field(default_factory=list)

    def degree(self) -> np.ndarray:
        d = np.zeros(len(self.nodes), int)
        for e in self.edges:
            d[e.u] += 1
            d[e.v] += 1
        return d


def offset_polyline(p: np.ndarray, d: float) -> np.ndarray:
    """Polyline (N, 2) shifted by d to its right (mitred vertex normals)."""
    seg = np.diff(p, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    nrm = np.stack([seg[:, 1], -seg[:, 0]], 1)           # right-hand normals
    vn = np.concatenate([nrm[:1], nrm[:-1] + nrm[1:], nrm[-1:]])
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    cosang = np.concatenate([[1.0], np.einsum("ij,ij->i", vn[1:-1], nrm[1:]), [1.0]])
    return p + vn * (d / np.maximum(cosang, 0.5))[:, None]


def _connected(n: int, edges: list[tuple[int, int]]) -> bool:
    adj = [[] for _ in range(n)]
    used = set()
    for a, b in edges:
        adj[a].append(b)
        adj[b].append(a)
        used.update((a, b))
    if not used:
        return True
    start = min(used)
    seen = {start}
    stack = [start]
    while stack:
        k = stack.pop()
        for m in adj[k]:
            if m not in seen:
                seen.add(m)
                stack.append(m)
    return seen == used


def _line_positions(lo: float, hi: float, rng, block) -> list[float]:
    """Centre-line positions across [lo, hi]: irregular spacing drawn from `block`."""
    pos = [lo + rng.uniform(0.3, 0.7) * block[0]]
    while True:
        nxt = pos[-1] + rng.uniform(*block)
        if nxt > hi - 0.3 * block[0]:
            break
        pos.append(nxt)
    return pos


def grid_graph(S: float, style: Style, width_scale: float, rng: np.random.Generator):
    """Jittered grid: nodes (K, 2), edge list of (u, v, width, main, polyline)."""
    h = S / 2
    xs = _line_positions(-h, h, rng, style.block_m)
    ys = _line_positions(-h, h, rng, style.block_m)
    w_local = [rng.uniform(*style.local_width_m) * width_scale for _ in range(len(xs) + len(ys))]
    main = [bool(rng.random() < style.p_main) for _ in range(len(xs) + len(ys))]
    nodes: list[tuple[float, float]] = []
    idx = {}
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            jx, jy = rng.uniform(-style.jitter_m, style.jitter_m, 2)
            idx[(i, j)] = len(nodes)
            nodes.append((x + jx, y + jy))
    out = 8.0  # border nodes a little outside the town, so streets leave it
    edges = []

    def add(a, b, line):
        w = style.main_width_m * width_scale if main[line] else w_local[line]
        edges.append([a, b, w, main[line]])

    for j in range(len(ys)):
        line = len(xs) + j
        left = len(nodes); nodes.append((-h - out, nodes[idx[(0, j)]][1]))
        right = len(nodes); nodes.append((h + out, nodes[idx[(len(xs) - 1, j)]][1]))
        chain = [left] + [idx[(i, j)] for i in range(len(xs))] + [right]
        for a, b in zip(chain[:-1], chain[1:]):
            add(a, b, line)
    for i in range(len(xs)):
        bot = len(nodes); nodes.append((nodes[idx[(i, 0)]][0], -h - out))
        top = len(nodes); nodes.append((nodes[idx[(i, len(ys) - 1)]][0], h + out))
        chain = [bot] + [idx[(i, j)] for j in range(len(ys))] + [top]
        for a, b in zip(chain[:-1], chain[1:]):
            add(a, b, i)
    nodes = np.array(nodes, float)
    # remove some local edges, never disconnecting the network
    keep = [True] * len(edges)
    for k in range(len(edges)):
        if edges[k][3] or rng.random() >= style.p_remove:
            continue
        keep[k] = False
        if not _connected(len(nodes), [(e[0], e[1]) for e, kk in zip(edges, keep) if kk]):
            keep[k] = True
    edges = [e for e, kk in zip(edges, keep) if kk]
    polys = [np.array([nodes[a], nodes[b]]) for a, b, _, _ in edges]
    return nodes, [(a, b, w, m, p) for (a, b, w, m), p in zip(edges, polys)]


def _bezier(a, b, bend, n=8):
    """Quadratic curve from a to b bulging `bend` metres to the left."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    c = (a + b) / 2 + bend * np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-12)
    t = np.linspace(0, 1, n)[:, None]
    return (1 - t) ** 2 * a + 2 * (1 - t) * t * c + t ** 2 * b


def radial_graph(S: float, style: Style, width_scale: float, rng: np.random.Generator):
    """Village: a green in the middle ringed by a road, curved spokes, an outer ring with gaps."""
    k = int(rng.integers(5, 8))
    base = rng.uniform(0, 2 * np.pi)
    ang = base + 2 * np.pi * np.arange(k) / k + rng.uniform(-0.25, 0.25, k) * (2 * np.pi / k)
    c = rng.uniform(-0.05, 0.05, 2) * S
    r0 = rng.uniform(12.0, 16.0)
    r1 = rng.uniform(0.22, 0.28) * S
    r2 = rng.uniform(0.40, 0.46) * S
    r3 = 0.78 * S
    wm = style.main_width_m * width_scale
    wl = lambda: rng.uniform(*style.local_width_m) * width_scale  # noqa: E731
    nodes = [c + r * np.array([np.cos(a), np.sin(a)]) for r in (r0, r1, r2, r3) for a in ang]
    nodes = np.array(nodes)
    N = lambda ring, i: ring * k + (i % k)  # noqa: E731
    edges = []

    def arc(ring, r, i, w, main, wobble):
        a0, a1 = ang[i], ang[(i + 1) % k]
        if a1 < a0:
            a1 += 2 * np.pi
        t = np.linspace(0, 1, max(4, int((a1 - a0) * r / 8)))
        rr = r + wobble * np.sin(np.pi * t)
        aa = a0 + (a1 - a0) * t
        p = c + np.stack([rr * np.cos(aa), rr * np.sin(aa)], 1)
        p[0], p[-1] = nodes[N(ring, i)], nodes[N(ring, i + 1)]
        edges.append((N(ring, i), N(ring, i + 1), w, main, p))

    for i in range(k):
        arc(0, r0, i, wm, True, 0.0)
        edges.append((N(0, i), N(1, i), wm, True, _bezier(nodes[N(0, i)], nodes[N(1, i)], rng.uniform(-0.12, 0.12) * (r1 - r0))))
        edges.append((N(1, i), N(2, i), wl(), False, _bezier(nodes[N(1, i)], nodes[N(2, i)], rng.uniform(-0.15, 0.15) * (r2 - r1))))
        if rng.random() < 0.6:
            edges.append((N(2, i), N(3, i), wl(), False, _bezier(nodes[N(2, i)], nodes[N(3, i)], rng.uniform(-0.1, 0.1) * (r3 - r2))))
    ring_edges = []
    for i in range(k):
        before = len(edges)
        arc(1, r1, i, wl(), False, rng.uniform(-0.08, 0.08) * r1)
        arc(2, r2, i, wl(), False, rng.uniform(-0.06, 0.06) * r2)
        ring_edges += list(range(before, len(edges)))
    keep = [True] * len(edges)
    for e in ring_edges:
        if rng.random() < style.p_remove + 0.15:
            keep[e] = False
            if not _connected(len(nodes), [(a[0], a[1]) for a, kk in zip(edges, keep) if kk]):
                keep[e] = True
    edges = [e for e, kk in zip(edges, keep) if kk]
    # drop unused nodes (outer ends of missing spokes) and renumber
    used = sorted({e[0] for e in edges} | {e[1] for e in edges})
    remap = {o: n for n, o in enumerate(used)}
    nodes = nodes[used]
    edges = [(remap[a], remap[b], w, m, p) for a, b, w, m, p in edges]
    green = Point(c).buffer(r0 - wm / 2 - 0.3, quad_segs=8)
    return nodes, edges, green


def _add_culdesacs(nodes, edges, S, style, width_scale, rng):
    """Dead-end stubs into blocks, ending in a turnaround circle (kept clear of other roads)."""
    n_target = int(round(style.n_culdesac * S * S / 1e4 * rng.uniform(0.6, 1.4)))
    if n_target == 0:
        return nodes, edges, []
    lines = [LineString(p) for *_, p in edges]
    tree = shapely.STRtree(lines)
    turn = []
    nodes = list(map(tuple, nodes))
    order = rng.permutation(len(edges))
    made = 0
    new_edges = list(edges)
    split = set()
    for k in order:
        if made >= n_target:
            break
        a, b, w, m, p = edges[k]
        if m or k in split or len(p) != 2:
            continue
        d = p[1] - p[0]
        L = np.linalg.norm(d)
        if L < 45:
            continue
        mid = p[0] + d * rng.uniform(0.4, 0.6)
        nrm = np.array([-d[1], d[0]]) / L * rng.choice([-1.0, 1.0])
        ln = rng.uniform(0.3, 0.42) * style.block_m[0]
        end = mid + nrm * ln
        r = 6.5 * width_scale
        stub = LineString([mid + nrm * (w / 2 + 1), end])
        clear = stub.buffer(r + style.sidewalk_m + 8.0)
        near = [n for n in tree.query(clear, predicate="intersects") if n != k]
        if len(near) or not (abs(end) < S / 2 - r).all():
            continue
        # split edge k at mid and hang the stub on it
        im = len(nodes); nodes.append(tuple(mid))
        ie = len(nodes); nodes.append(tuple(end))
        new_edges[k] = None
        new_edges.append((a, im, w, m, np.array([p[0], mid])))
        new_edges.append((im, b, w, m, np.array([mid, p[1]])))
        wl = rng.uniform(*style.local_width_m) * width_scale
        new_edges.append((im, ie, wl, False, np.array([mid, end])))
        turn.append((float(end[0]), float(end[1]), float(r)))
        lines.append(LineString([mid, end]))
        tree = shapely.STRtree(lines)
        split.add(k)
        made += 1
    return np.array(nodes), [e for e in new_edges if e is not None], turn


def build_network(S: float, style: Style, layout: str, width_scale: float,
                  rng: np.random.Generator) -> RoadNetwork:
    green = None
    if layout == "grid":
        nodes, edges = grid_graph(S, style, width_scale, rng)
    else:
        nodes, edges, green = radial_graph(S, style, width_scale, rng)
    nodes, edges, turn = _add_culdesacs(nodes, edges, S, style, width_scale, rng)
    bounds = sbox(-S / 2, -S / 2, S / 2, S / 2)
    qs = 4
    pieces = [LineString(p).buffer(w / 2, quad_segs=qs) for _, _, w, _, p in edges]
    pieces += [Point(x, y).buffer(r, quad_segs=qs + 2) for x, y, r in turn]
    # one fixed precision grid for every overlay, so road, sidewalk, plazas and parcels share
    # exact boundaries and never overlap by a sliver
    g = GRID
    road = shapely.intersection(shapely.union_all(pieces, grid_size=g), bounds, grid_size=g)
    if style.sidewalk_m > 0:
        sw = [LineString(p).buffer(w / 2 + style.sidewalk_m, quad_segs=qs) for _, _, w, _, p in edges]
        sw += [Point(x, y).buffer(r + style.sidewalk_m, quad_segs=qs + 2) for x, y, r in turn]
        sidewalk = shapely.intersection(shapely.union_all(sw, grid_size=g), bounds, grid_size=g)
        sidewalk = shapely.difference(sidewalk, road, grid_size=g)
    else:
        sidewalk = shapely.Polygon()
    plazas = shapely.Polygon()
    if green is not None:
        plazas = shapely.difference(shapely.intersection(green, bounds, grid_size=g), road, grid_size=g)
    redges = [RoadEdge(i, int(a), int(b), float(w), np.asarray(p, float), bool(m))
              for i, (a, b, w, m, p) in enumerate(edges)]
    net = RoadNetwork(nodes, redges, road, sidewalk, plazas, turn)
    net.lanes = make_lanes(net, bounds)
    return net


def make_lanes(net: RoadNetwork, bounds) -> list[Lane]:
    """Two lanes per edge (forward, backward), clipped to the town; ids in edge order."""
    lanes = []
    for e in net.edges:
        for fwd in (True, False):
            p = e.polyline if fwd else e.polyline[::-1]
            q = offset_polyline(p, e.lane_offset)
            g = LineString(q).intersection(bounds)
            parts = [x for x in shapely.get_parts(g) if x.geom_type == "LineString" and x.length > 1]
            if not parts:
                continue
            q = np.asarray(max(parts, key=lambda x: x.length).coords)
            lanes.append(Lane(len(lanes), e.id, e.u if fwd else e.v, e.v if fwd else e.u, q))
    return lanes
