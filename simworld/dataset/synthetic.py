"""Procedural stand-in samples for tests and benchmarks (no renderer needed).

The arrays are cheap but geometrically honest: the ground depth is the exact depth of a flat
ground plane z = 0 seen by the sample's real camera model (0 above the horizon, class void),
with a few "building" boxes of constant depth on top, and the satellite tile is a north-up
pattern of road/terrain stripes with the same instance ids. Good enough to exercise every file,
resize and export path with real SPEC meta.json content.
"""

from __future__ import annotations

import math

import numpy as np

from simworld.classes import BUILDING, ROAD, TERRAIN, VOID
from simworld.dataset.layout import SampleData, build_meta
from simworld.geometry import OrthoCamera, ground_camera_from_fov


def make_sample(sample_id: str, town_id: str = "town0", split: str = "train", *,
                model: str = "pinhole", width: int = 128, height: int = 64, sat_size: int = 64,
                mpp: float = 0.5, x: float | None = None, y: float | None = None,
                yaw_deg: float | None = None, z: float = 1.65, seed: int = 0,
                semi: bool = False, sequence: tuple[str, int] | None = None,
                extra: dict | None = None) -> SampleData:
    """A deterministic synthetic sample; unspecified pose parts are drawn from `seed`."""
    rng = np.random.default_rng([seed, int.from_bytes(sample_id.encode()[:8].ljust(8, b"\0"), "little")])
    x = float(rng.uniform(-20, 20)) if x is None else float(x)
    y = float(rng.uniform(-20, 20)) if y is None else float(y)
    yaw_deg = float(rng.uniform(-179, 180)) if yaw_deg is None else float(yaw_deg)
    cam = ground_camera_from_fov(model, width, height, 90.0)
    extent = sat_size * mpp
    # Tile centre offset so the camera sits inside the central quarter (as vigor-like tiles do).
    off = rng.uniform(-extent / 8, extent / 8, size=2)
    sat = OrthoCamera(sat_size, mpp, (x - off[0], y - off[1]))
    semi_centers = None
    if semi:
        semi_centers = [(sat.center[0] + dx * extent / 2, sat.center[1] + dy * extent / 2)
                        for dx, dy in ((1, 0), (0, 1), (1, 1))]
    meta = build_meta(sample_id, town_id, split, cam, x, y, z, yaw_deg, sat, sequence=sequence,
                      semi_centers=semi_centers, extra=extra)

    # (H, W, 3) camera-frame rays; camera y is down, so y > 0 looks at the ground.
    rays = cam.rays()
    down = rays[..., 1]
    hit = down > 1e-6
    t = np.where(hit, z / np.where(hit, down, 1.0), 0.0)  # ray parameter to the plane z = 0
    depth = t * (rays[..., 2] if cam.depth_kind == "z" else np.linalg.norm(rays, axis=-1))
    depth = np.where(hit & (depth < 200.0) & cam.valid_pixels(), depth, 0.0).astype(np.float32)
    sem = np.where(depth > 0, TERRAIN, VOID).astype(np.uint8)
    inst = np.zeros((height, width), np.uint16)
    # A road band in the lower third, and a few building boxes.
    sem[(depth > 0) & (np.arange(height)[:, None] > height * 0.8)] = ROAD
    inst[sem == ROAD] = 1
    for k in range(3):
        u0 = int(rng.integers(0, width - width // 6))
        v0 = int(rng.integers(height // 6, height // 2))
        box = (slice(v0 - height // 8, v0 + height // 16), slice(u0, u0 + width // 6))
        depth[box] = float(rng.uniform(5, 40))
        sem[box] = BUILDING
        inst[box] = 100 + k
    rgb = (np.stack([sem * 30, (inst % 7) * 35, np.clip(depth * 4, 0, 255)], -1)
           + rng.integers(0, 20, (height, width, 3))).clip(0, 255).astype(np.uint8)

    xy = sat.pixel_xy()
    road = (np.abs(xy[..., 0] % 20.0 - 10.0) < 3.0) | (np.abs(xy[..., 1] % 25.0 - 12.0) < 3.0)
    s_sem = np.where(road, ROAD, TERRAIN).astype(np.uint8)
    s_inst = np.where(road, 1, 0).astype(np.uint16)
    s_height = np.where(road, 0.0, 0.05).astype(np.float32)
    s_rgb = np.stack([s_sem * 40, (xy[..., 0] * 3 % 255), (xy[..., 1] * 3 % 255)], -1).astype(np.uint8)
    semis = {}
    if semi:
        for i, c in enumerate(semi_centers, 1):
            pxy = OrthoCamera(sat_size, mpp, c).pixel_xy()
            semis[f"satellite_semi{i}"] = np.stack(
                [np.full(pxy.shape[:2], 40 * i), pxy[..., 0] * 3 % 255, pxy[..., 1] * 3 % 255],
                -1).astype(np.uint8)
    return SampleData(meta, rgb, depth, sem, inst, s_rgb, s_height, s_sem, s_inst, **semis).validate()


def yaw_rad(sample: SampleData) -> float:
    return math.radians(sample.meta["ground"]["pose"]["yaw_deg"])


def town_files(town_id: str) -> dict[str, bytes]:
    """Placeholder towns/TOWN_ID files for fixtures (not a real USD stage: tests only)."""
    return {"town.json": (f'{{"town_id": "{town_id}", "synthetic": true}}\n').encode(),
            "scene.usdc": f"synthetic placeholder for {town_id}\n".encode()}


def write_towns(writer, metas_or_samples) -> None:
    """Write placeholder town files for every town the given samples (or metas) name."""
    towns = {(m.meta if hasattr(m, "meta") else m)["town_id"] for m in metas_or_samples}
    for t in sorted(towns):
        writer.write_town_files(t, town_files(t))
