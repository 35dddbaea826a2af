"""3D-grounded alignment (paper Sec. 3.3): the 2D-3D-2D pathway.

ground node (u, v) + depth --back-project--> camera point --pose hypothesis (x, y, yaw; camera
z known)--> world point --project--> target view pixel --> sample the target's multi-scale
embedding and reliability maps.

All camera and pose math comes from `simworld.geometry` (the one home of it): the batch's
ground camera object (unproject, in_view), ground_cam_to_world / world_to_ground_cam,
ortho_project, pixel_to_grid.

Targets: `SatelliteTarget` (ortho tile; the localization case) and `GroundTarget` (another
ground image with its own known pose and camera; ground-to-ground transfer).
Sampling is bilinear `grid_sample(align_corners=False)` with g = 2 u / W - 1 (SPEC); maps of a
camera that wraps (equirect) are padded circularly so sampling across u = 0 = W is continuous.
A node the target cannot see (outside the tile / image, behind the camera) reads a zero
embedding and a zero reliability logit, so its cosine is 0 (grid_sample's zero padding, made
explicit) while it keeps a softmax weight, as the authors' code does. With a target's
`outside_logit` set (ModelConfig.outside_nodes: drop) its reliability logit is that value
instead (-1e4: no weight), so a hypothesis is scored on the nodes the target sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from simworld.geometry import (
    GroundCamera, ground_cam_to_world, ortho_project, pixel_to_grid, world_to_ground_cam,
)


def backproject(uv: torch.Tensor, depth: torch.Tensor, camera: GroundCamera) -> torch.Tensor:
    """Ground pixels (B, N, 2) + depth (B, N) of the (batched) camera's depth_kind ->
    camera-frame points (B, N, 3): z-depth X = d K^-1 [u, v, 1], range d along the unit ray."""
    return camera.unproject(uv, depth)


def to_world(points_cam: torch.Tensor, poses: torch.Tensor, cam_z: torch.Tensor) -> torch.Tensor:
    """Camera points (B, N, 3) under hypotheses (B, K, 3) = (x, y, yaw) -> world (B, K, N, 3)."""
    z = cam_z[:, None].expand_as(poses[..., 0])
    return ground_cam_to_world(points_cam[:, None], poses[..., 0], poses[..., 1], z, poses[..., 2])


def sample_maps(maps: list[torch.Tensor], uv: torch.Tensor, width: int, height: int,
                wrap: bool = False) -> list[torch.Tensor]:
    """Bilinear samples of every map at full-resolution pixels.

    maps[l]: (B, C, h_l, w_l) covering the same field as a width x height image;
    uv: (B, M, 2) full-resolution pixel coordinates. Returns [(B, M, C)] per map.
    wrap: the maps are periodic in u (equirect): sample across u = 0 = width continuously.
    """
    return [s.transpose(1, 2) for s in sample_maps_cf(maps, uv, width, height, wrap)]


def sample_maps_cf(maps: list[torch.Tensor], uv: torch.Tensor, width: int, height: int,
                   wrap: bool = False) -> list[torch.Tensor]:
    """`sample_maps` channels first: [(B, C, M)] per map (grid_sample's own layout, so the
    scoring reduces over C without a transposed copy of K x N x C samples)."""
    out = []
    B, M, _ = uv.shape
    for m in maps:
        h, w = m.shape[-2:]
        if wrap:
            u = torch.remainder(uv[..., 0], float(width)) * (w / width) + 1.0  # padded map px
            v = uv[..., 1] * (h / height)
            grid = pixel_to_grid(torch.stack([u, v], -1), w + 2, h)
            m = F.pad(m, (1, 1, 0, 0), mode="circular")
        else:
            grid = pixel_to_grid(uv, width, height)
        s = F.grid_sample(m, grid.view(B, M, 1, 2).to(m.dtype), mode="bilinear",
                          padding_mode="zeros", align_corners=False)
        out.append(s[..., 0])
    return out


@dataclass
class SatelliteTarget:
    """A satellite tile's multi-scale maps and its ortho camera (per sample)."""

    emb: list[torch.Tensor]   # [(B, E, S/l, S/l)] for l = 1, 2, 4, 8
    rel: list[torch.Tensor]   # [(B, 1, S/l, S/l)]
    center: torch.Tensor      # (B, 2) world (x, y) of the tile centre
    mpp: torch.Tensor         # (B,) metres per pixel at full resolution S
    size: int                 # S
    outside_logit: float | None = None   # reliability logit of unseen nodes (None: 0)

    wrap = False

    @property
    def width(self) -> int:
        return self.size

    @property
    def height(self) -> int:
        return self.size

    def project(self, world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World (B, K, N, 3) -> pixels (B, K, N, 2), inside-the-tile mask (B, K, N)."""
        uv = ortho_project(world[..., :2], self.center[:, None, None], self.size,
                           self.mpp[:, None, None])
        inside = (uv >= 0).all(-1) & (uv < self.size).all(-1)
        return uv, inside

    def index(self, idx: torch.Tensor) -> "SatelliteTarget":
        return SatelliteTarget([e[idx] for e in self.emb], [r[idx] for r in self.rel],
                               self.center[idx], self.mpp[idx], self.size, self.outside_logit)

    def mirrored(self) -> "SatelliteTarget":
        """The tiles mirrored east-west about their centres (maps flipped along u): pixel u
        -> S - u, world x -> 2 cx - x. The same features in mirrored geometry: a misaligned
        tile that no pose-independent (bag-of-features) score tells from the real one."""
        return SatelliteTarget([e.flip(-1) for e in self.emb], [r.flip(-1) for r in self.rel],
                               self.center, self.mpp, self.size, self.outside_logit)


@dataclass
class GroundTarget:
    """Another ground image (the reference) with its own known pose."""

    emb: list[torch.Tensor]   # [(B, E, H/l, W/l)]
    rel: list[torch.Tensor]   # [(B, 1, H/l, W/l)]
    pose: torch.Tensor        # (B, 3) reference (x, y, yaw)
    cam_z: torch.Tensor       # (B,) reference camera world z
    camera: GroundCamera      # the reference images' (batched) camera
    outside_logit: float | None = None   # reliability logit of unseen nodes (None: 0)

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height

    @property
    def wrap(self) -> bool:
        return self.camera.wraps

    def project(self, world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World (B, K, N, 3) -> reference pixels (B, K, N, 2), visible mask (B, K, N)."""
        p = self.pose[:, None]
        cam = world_to_ground_cam(world, p[..., 0], p[..., 1], self.cam_z[:, None], p[..., 2])
        uv, _, visible = self.camera.in_view(cam)
        return uv, visible

    def index(self, idx: torch.Tensor) -> "GroundTarget":
        return GroundTarget([e[idx] for e in self.emb], [r[idx] for r in self.rel],
                            self.pose[idx], self.cam_z[idx], self.camera.index(idx),
                            self.outside_logit)


def sample_target(target, world: torch.Tensor
                  ) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor]:
    """A target's maps sampled at projected world points, before any masking.

    world: (B, K, N, 3). Returns the embeddings per scale l (L = 4) channels first,
    [(B, E, K, N)], the reliability logits (B, K, L, N) and the mask of the points the target
    sees, (B, K, N) bool. One grid_sample per scale reads both (split, not sliced: the split's
    backward is one concatenation where two slices would each fill a zero tensor).
    """
    B, K, N, _ = world.shape
    uv, inside = target.project(world)
    maps = [torch.cat([e, r], 1) for e, r in zip(target.emb, target.rel)]
    samples = sample_maps_cf(maps, uv.reshape(B, K * N, 2), target.width, target.height,
                             target.wrap)
    parts = [s.view(B, -1, K, N).split([s.shape[1] - 1, 1], 1) for s in samples]
    rel = torch.cat([r for _, r in parts], 1).transpose(1, 2)              # (B, K, L, N)
    return [e for e, _ in parts], rel, inside


def target_reliability(rel: torch.Tensor, inside: torch.Tensor,
                       outside_logit: float | None) -> torch.Tensor:
    """Reliability logits r_t (B, K, L, N) from `sample_target`'s: zero (or `outside_logit`)
    where the target does not see the point."""
    mask = inside[:, :, None, :]
    if outside_logit is not None:
        return torch.where(mask, rel, torch.full_like(rel, outside_logit))
    return rel * mask.to(rel.dtype)


def align(target, world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample a target's maps at projected world points.

    world: (B, K, N, 3). Returns embeddings (B, K, L, N, E) and reliability logits (B, K, L, N)
    for the L = 4 scales; invisible nodes read zeros.
    """
    embs, rel, inside = sample_target(target, world)
    emb = torch.stack(embs, 1).permute(0, 3, 1, 4, 2)                     # (B, K, L, N, E)
    emb = emb * inside[:, :, None, :, None].to(emb.dtype)
    return emb, target_reliability(rel, inside, target.outside_logit)
