"""Pose hypotheses (x, y, yaw) around a centre: regular grids and random perturbations.

Grid order: index k = (ix * n_xy + iy) * n_yaw + iyaw (x outer, yaw inner), so scores reshape
to (B, n_xy, n_xy, n_yaw) as a score map, or (B, n_xy^2, n_yaw) for the 2-DoF max over
translation. Offsets along x, y are linspace(-max, max, n) (world east / north metres).
Yaw offsets: linspace(-max, max, n) for a partial range; for the full circle (max >= 180 deg)
n evenly spaced angles 2 pi (k - n // 2) / n, so -180 and +180 are not both scored.
For odd n the centre (offset 0, 0, 0) is hypothesis K // 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from simworld.geometry import wrap_rad

FULL_CIRCLE = math.pi - 1e-6


def axis_offsets(n: int, max_value: float, device=None, dtype=torch.float32) -> torch.Tensor:
    if n == 1:
        return torch.zeros(1, device=device, dtype=dtype)
    return torch.linspace(-max_value, max_value, n, device=device, dtype=dtype)


def yaw_offsets(n: int, max_yaw: float, device=None, dtype=torch.float32) -> torch.Tensor:
    if n > 1 and max_yaw >= FULL_CIRCLE:
        k = torch.arange(n, device=device, dtype=dtype) - n // 2
        return 2.0 * math.pi * k / n
    return axis_offsets(n, max_yaw, device, dtype)


def grid_step(n: int, max_value: float, is_yaw: bool = False) -> float:
    """Spacing of the grid along one axis (0 for a single step)."""
    if n == 1:
        return 0.0
    if is_yaw and max_value >= FULL_CIRCLE:
        return 2.0 * math.pi / n
    return 2.0 * max_value / (n - 1)


def grid_offsets(n_xy: int, n_yaw: int, max_xy: float, max_yaw: float, device=None,
                 dtype=torch.float32) -> torch.Tensor:
    """(n_xy^2 n_yaw, 3) offsets (dx, dy, dyaw) in the grid order above."""
    xy = axis_offsets(n_xy, max_xy, device, dtype)
    yaw = yaw_offsets(n_yaw, max_yaw, device, dtype)
    gx, gy, gyaw = torch.meshgrid(xy, xy, yaw, indexing="ij")
    return torch.stack([gx, gy, gyaw], -1).reshape(-1, 3)


def centre_index(n_xy: int, n_yaw: int) -> int:
    """Index of the zero offset (exists when n_xy and n_yaw are odd, or n_yaw is full-circle)."""
    return ((n_xy // 2) * n_xy + n_xy // 2) * n_yaw + n_yaw // 2


def apply_offsets(centre: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """centre (B, 3) + offsets (K, 3) or (B, K, 3) -> (B, K, 3), yaw wrapped to (-pi, pi]."""
    poses = centre[:, None, :] + offsets
    return torch.cat([poses[..., :2], wrap_rad(poses[..., 2:])], -1)


def clamp_to_box(poses: torch.Tensor, centre: torch.Tensor, max_xy: float,
                 max_yaw: float) -> torch.Tensor:
    """poses (B, K, 3) moved into the search box around `centre` (B, 3): each translation
    offset clipped to +-max_xy, the yaw offset (wrapped) to +-max_yaw unless the box spans
    the full circle. A search never answers outside the region its prior allows."""
    d = poses - centre[:, None, :]
    dxy = d[..., :2].clamp(-max_xy, max_xy)
    dyaw = wrap_rad(d[..., 2:])
    if max_yaw < FULL_CIRCLE:
        dyaw = dyaw.clamp(-max_yaw, max_yaw)
    return apply_offsets(centre, torch.cat([dxy, dyaw], -1))


def grid_hypotheses(centre: torch.Tensor, n_xy: int, n_yaw: int, max_xy: float,
                    max_yaw: float) -> torch.Tensor:
    """(B, 3) centres -> (B, n_xy^2 n_yaw, 3) grid hypotheses."""
    return apply_offsets(centre, grid_offsets(n_xy, n_yaw, max_xy, max_yaw, centre.device,
                                              centre.dtype))


@dataclass(frozen=True)
class RowSlice:
    """A seeded generator whose draws cover a global batch of `total` rows, of which this
    process owns rows [start, start + B). Every process draws the whole (total, ...) block and
    keeps its slice, so random hypotheses do not depend on how a batch is split over processes."""

    generator: torch.Generator
    start: int = 0
    total: int | None = None


def mirror_pose(pose: torch.Tensor, center: torch.Tensor) -> torch.Tensor:
    """(B, 3) poses -> their mirror images about the north-south line through `center` (B, 2),
    the frame of `SatelliteTarget.mirrored`: x -> 2 cx - x, yaw -> pi - yaw (SPEC: yaw
    counter-clockwise from east)."""
    return torch.stack([2 * center[:, 0] - pose[:, 0], pose[:, 1],
                        wrap_rad(math.pi - pose[:, 2])], -1)


def outside_box_hypotheses(centre: torch.Tensor, tile_center: torch.Tensor,
                           tile_half_m: torch.Tensor, box_m: float, k: int,
                           generator: "torch.Generator | RowSlice",
                           oversample: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
    """Poses on a tile that lie outside the +-box_m square around a noisy translation.

    centre (B, 3) noisy poses; tile_center (B, 2) world (x, y) of each tile's centre;
    tile_half_m (B,) half its side in metres. Returns poses (B, k, 3), (x, y) uniform over the
    tile outside the square (Chebyshev distance from the centre's translation > box_m) and yaw
    uniform in [-pi, pi), and ok (B,) bool, False for a row whose tile holds no such place
    (its poses are then meaningless). Drawn by rejection: `oversample` k uniform draws per row,
    the first k outside the square kept (cycled where fewer are).
    """
    B, M = centre.shape[0], oversample * k
    u = uniform_rows(generator, B, M, 3).to(centre.device)                   # float64
    xy = tile_center.double()[:, None] + (2.0 * u[..., :2] - 1.0) * tile_half_m.double()[:, None, None]
    outside = ((xy - centre.double()[:, None, :2]).abs() > box_m).any(-1)   # (B, M)
    first = torch.sort((~outside).to(torch.int8), dim=1, stable=True).indices   # outside first
    count = outside.sum(1)
    pick = first.gather(1, torch.arange(k, device=centre.device)[None] % count.clamp_min(1)[:, None])
    poses = torch.cat([xy, ((2.0 * u[..., 2:] - 1.0) * math.pi)], -1)
    poses = poses.gather(1, pick[..., None].expand(B, k, 3))
    return poses.to(centre.dtype), count > 0


def outside_band_hypotheses(centre: torch.Tensor, box_m: float, band_rad: float, k: int,
                            generator: "torch.Generator | RowSlice") -> torch.Tensor:
    """Poses inside the +-box_m square around a noisy translation whose yaw lies outside the
    +-band_rad band around the noisy yaw.

    centre (B, 3) noisy poses -> (B, k, 3): (x, y) uniform in the square, yaw = centre yaw +
    band_rad + u (2 pi - 2 band_rad), u uniform in [0, 1), wrapped to (-pi, pi].
    """
    u = uniform_rows(generator, centre.shape[0], k, 3).to(centre.device)      # float64
    c = centre.double()[:, None]
    xy = c[..., :2] + (2.0 * u[..., :2] - 1.0) * box_m
    yaw = wrap_rad(c[..., 2:] + band_rad + u[..., 2:] * (2.0 * math.pi - 2.0 * band_rad))
    return torch.cat([xy, yaw], -1).to(centre.dtype)


def uniform_rows(generator: "torch.Generator | RowSlice", B: int, *shape: int) -> torch.Tensor:
    """(B, *shape) float64 uniform [0, 1) draws: this process's rows of the global draw."""
    if isinstance(generator, RowSlice):
        total = generator.total if generator.total is not None else B
        if generator.start + B > total:
            raise ValueError(f"rows {generator.start}..{generator.start + B} exceed the global "
                             f"batch of {total}")
        u = torch.rand(total, *shape, generator=generator.generator, dtype=torch.float64)
        return u[generator.start: generator.start + B]
    return torch.rand(B, *shape, generator=generator, dtype=torch.float64)


def random_hypotheses(centre: torch.Tensor, k: int, max_xy: float, max_yaw: float,
                      generator: "torch.Generator | RowSlice") -> torch.Tensor:
    """(B, 3) -> (B, k, 3): uniform perturbations in [-max_xy, max_xy]^2 x [-max_yaw, max_yaw].

    `generator` (a seeded torch.Generator on the CPU) makes the draw reproducible; it is
    required so no code path depends on the global RNG (a `RowSlice` under DDP).
    """
    B = centre.shape[0]
    u = uniform_rows(generator, B, k, 3)
    scale = torch.tensor([max_xy, max_xy, max_yaw], dtype=torch.float64)
    offsets = ((2.0 * u - 1.0) * scale).to(device=centre.device, dtype=centre.dtype)
    return apply_offsets(centre, offsets)
