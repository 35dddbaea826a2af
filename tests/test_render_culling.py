"""MuJoCo view culling and the spatial split of large meshes (simworld/render/mujoco_backend.py).

Culling hides, per render, every geom whose bounding sphere lies outside the view: on a real town
it must leave every pixel of every camera model unchanged. The split of a large static mesh into
48 m cells keeps the same triangles: each face lands in exactly one piece, in its own cell.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import simworld.render.mujoco_backend as MB
from simworld.geometry import (
    EquirectCamera, OrthoCamera, PinholeCamera, ground_T_world_cam, pinhole_intrinsics,
)
from simworld.render import AppearanceConfig, RenderOptions, make_renderer, sample_appearance
from simworld.town.build import build_town
from simworld.town.config import TownConfig

EQ = EquirectCamera(256, 128)
PIN = PinholeCamera(310, 94, pinhole_intrinsics(310, 94, 81.0))


@pytest.fixture(scope="module")
def town():
    return build_town(TownConfig(style="suburb", size_m=160), 3)


def _views(r, town, shadows: bool):
    """Ground (panorama, pinhole) and satellite renders at three places of the town."""
    rng = np.random.default_rng(0)
    cfg = AppearanceConfig(shadows=shadows)
    x0, y0, x1, y1 = town.scene.bounds
    out = []
    for _ in range(3):
        x, y = rng.uniform(x0 + 20, x1 - 20), rng.uniform(y0 + 20, y1 - 20)
        T = ground_T_world_cam(x, y, float(town.ground_height(x, y)) + 1.6,
                               rng.uniform(-np.pi, np.pi))
        ga, sa = sample_appearance(cfg, "ground", rng), sample_appearance(cfg, "satellite", rng)
        out += [r.render_ground(EQ, T, ga), r.render_ground(PIN, T, ga),
                r.render_ortho(OrthoCamera(128, 0.4, (x, y)), sa),
                r.render_ortho(OrthoCamera(96, 0.2, (x, y)), None)]
    return out


@pytest.mark.parametrize("shadows", [False, True])
def test_culling_leaves_every_pixel_unchanged(town, shadows):
    opts = RenderOptions(max_width=512, max_height=512)
    with make_renderer(town.scene, "mujoco", opts) as culled, \
            make_renderer(town.scene, "mujoco", dataclasses.replace(opts, cull=False)) as full:
        a, b = _views(culled, town, shadows), _views(full, town, shadows)
        if not shadows:   # the views do skip geometry (else this test proves nothing)
            culled.render_ortho(OrthoCamera(96, 0.2, town.scene.bounds[:2]), None)
            hidden = culled.model.geom_group[culled._mesh_geoms] == MB._HIDDEN_GROUP
            assert hidden.mean() > 0.5
    for va, vb in zip(a, b):
        for field in ("rgb", "depth", "semantic", "instance"):
            x, y = getattr(va, field), getattr(vb, field)
            assert (x is None and y is None) or np.array_equal(x, y), field


def test_culling_does_not_stick_across_set_transients(town):
    """A render culls most of the town; setting the vehicles afterwards must not take that
    culled set as hidden: a wide view then matches a fresh renderer's."""
    opts = RenderOptions(max_width=512, max_height=512)
    sat = town.scene.transient_objects
    x0, y0, x1, y1 = town.scene.bounds
    wide = OrthoCamera(400, (x1 - x0) / 400 * 1.05, ((x0 + x1) / 2, (y0 + y1) / 2))
    with make_renderer(town.scene, "mujoco", opts) as r, \
            make_renderer(town.scene, "mujoco", opts) as fresh:
        r.set_transients(sat[: len(sat) // 2])
        r.render_ortho(OrthoCamera(64, 0.2, (x0 + 5, y0 + 5)), None)   # a corner: most culled
        r.set_transients(sat)
        fresh.set_transients(sat)
        a, b = r.render_ortho(wide, None), fresh.render_ortho(wide, None)
    assert np.array_equal(a.instance, b.instance) and np.array_equal(a.depth, b.depth)
    assert {o.instance_id for o in sat if len(o.faces)} - set(np.unique(a.instance)) == set()


def test_spatial_chunks_keep_every_face_once():
    rng = np.random.default_rng(1)
    n = 3000
    verts = np.concatenate([rng.uniform(-100, 100, (n, 2)), rng.uniform(0, 3, (n, 1))], 1)
    faces = rng.integers(0, n, (MB.CHUNK_MIN_FACES + 500, 3)).astype(np.int32)
    uv = rng.uniform(0, 1, (n, 2))
    pieces = MB._spatial_chunks(verts, faces, uv)
    assert len(pieces) > 4
    got_v = np.concatenate([pv[pf].reshape(len(pf), -1) for pv, pf, _ in pieces])
    got_uv = np.concatenate([pu[pf].reshape(len(pf), -1) for _, pf, pu in pieces])
    order = np.lexsort(got_v.T[::-1])
    ref_v = verts[faces].reshape(len(faces), -1)
    ref_order = np.lexsort(ref_v.T[::-1])
    assert np.array_equal(got_v[order], ref_v[ref_order])            # the same triangles
    assert np.array_equal(got_uv[order], uv[faces].reshape(len(faces), -1)[ref_order])
    for pv, pf, _ in pieces:   # each piece within one cell (by face centroid)
        c = pv[pf].mean(axis=1)[:, :2]
        cell = np.floor((c - verts[faces].mean(axis=1)[:, :2].min(axis=0)) / MB.CHUNK_M)
        assert (cell == cell[0]).all()
    from simworld.dataset.io import ENCODING   # dataset.json names the cell the renders used
    assert ENCODING["mesh_chunks_m"] == MB.CHUNK_M
    small = MB._spatial_chunks(verts, faces[:10], uv)   # a small mesh stays whole
    assert len(small) == 1 and np.array_equal(small[0][1], faces[:10])


def test_split_meshes_render_the_same_labels(town, monkeypatch):
    """The split changes only float rounding of the vertices MuJoCo stores (relative to each
    piece's centre): labels agree, depth within millimetres."""
    opts = RenderOptions(max_width=512, max_height=512)
    with make_renderer(town.scene, "mujoco", opts) as split:
        a = _views(split, town, False)
        n_split = split.model.ngeom
    monkeypatch.setattr(MB, "CHUNK_MIN_FACES", 10 ** 9)
    with make_renderer(town.scene, "mujoco", opts) as whole:
        b = _views(whole, town, False)
        assert whole.model.ngeom < n_split
    for va, vb in zip(a, b):
        assert np.mean(va.instance != vb.instance) < 1e-3
        same = (va.instance == vb.instance) & (va.instance > 0)
        assert np.quantile(np.abs(va.depth - vb.depth)[same], 0.999) < 0.01


def test_a_lone_triangle_renders(monkeypatch):
    """MuJoCo refuses meshes of fewer than 4 vertices; a one-face object, and a one-face cell of
    a split mesh (the radial suburb of kitti-like's training towns had one), still render: its
    pixels carry its labels."""
    from simworld.scene import Scene, SceneObject
    tri = SceneObject("tri", 1, 7, [[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [0.0, 10.0, 0.0]],
                      [[0, 1, 2]])
    # a 3000-face strip split into cells, one of which (the far one) holds a single face
    n = 1500
    xs = np.linspace(100.0, 140.0, n + 1)
    verts = np.concatenate([np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], 1),
                            np.stack([xs, np.ones_like(xs), np.zeros_like(xs)], 1),
                            [[200.0, 0.0, 0.0], [201.0, 0.0, 0.0], [200.0, 1.0, 0.0]]])
    quads = [[i, i + 1, n + 2 + i] for i in range(n)] + [[i, n + 2 + i, n + 1 + i] for i in range(n)]
    strip = SceneObject("strip", 2, 8, verts, np.array(quads + [[2 * n + 2, 2 * n + 3, 2 * n + 4]]))
    assert len(MB._spatial_chunks(strip.vertices, strip.faces, None)[-1][1]) == 1
    scene = Scene([tri, strip], bounds=(-20.0, -20.0, 220.0, 20.0))
    with make_renderer(scene, "mujoco", RenderOptions(max_width=64, max_height=64)) as r:
        v = r.render_ortho(OrthoCamera(32, 0.25, (0.0, 0.0)), None)
        hit = v.instance == 7
        assert hit[16, 16] and hit.mean() > 0.2
        assert np.all(v.semantic[hit] == 1)
        far = r.render_ortho(OrthoCamera(16, 0.05, (200.3, 0.3)), None)
        assert (far.instance == 8).mean() > 0.3
