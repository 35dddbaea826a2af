"""Structure head (ground only) and semantic head (both views), shared across scales.

Both are per-pixel MLPs (1x1 convolutions) applied to each DPT level with the same weights.

- `StructureHead`: depth logits over D bins uniform in log depth on [d_min, d_max]; depth =
  softmax(logits) . bins (paper eq. 3); log-variance map clamped to [-c, c]. With `ray_input`
  (ModelConfig.depth_ray_input) both MLPs also read the sine and cosine of each pixel's ray
  elevation (`ray_elevation_maps`): a level camera at a known height sees the ground at a depth
  set by the elevation alone, which a per-pixel MLP cannot otherwise tell from its features.
- `SemanticHead`: E-dim embedding map and a reliability map (logits, used inside softmax).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from simworld.geometry import GroundCamera


def mlp(cin: int, cout: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, hidden, 1), nn.ReLU(inplace=True), nn.Conv2d(hidden, cout, 1))


RAY_CHANNELS = 2   # sin and cos of the ray elevation
INIT_LOG_SIGMA = 0.5   # width in log depth of the initial depth distribution (depth_init_m)


def map_pixel_uv(height: int, width: int, stride: int, device) -> torch.Tensor:
    """(height / l, width / l, 2) float64 image pixel positions of a stride-l map's pixel
    centres: map pixel (i, j) sits at ((j + 0.5) l, (i + 0.5) l) (SPEC convention)."""
    h, w = height // stride, width // stride
    v, u = torch.meshgrid((torch.arange(h, device=device, dtype=torch.float64) + 0.5) * stride,
                          (torch.arange(w, device=device, dtype=torch.float64) + 0.5) * stride,
                          indexing="ij")
    return torch.stack([u, v], -1)


def ray_elevation_maps(camera: GroundCamera, height: int, width: int,
                       strides, device, dtype=torch.float32) -> list[torch.Tensor]:
    """(sin e, cos e) of the ray through every map pixel's centre, per stride.

    camera: the (batched) camera of the height x width image. Map pixel (i, j) of stride l sits
    at image pixel ((j + 0.5) l, (i + 0.5) l) (SPEC convention).
    Returns [(B or 1, 2, height / l, width / l)]; e > 0 looks up (camera y is down).
    """
    out = []
    for l in strides:
        uv = map_pixel_uv(height, width, l, device)
        ray = camera.rays_at(uv[None])                    # (B or 1, h, w, 3), float64
        ray = ray / ray.norm(dim=-1, keepdim=True)
        sin_e = -ray[..., 1]
        out.append(torch.stack([sin_e, (1 - sin_e ** 2).clamp_min(0).sqrt()], 1).to(dtype))
    return out


class StructureHead(nn.Module):
    def __init__(self, c: int, bins: int = 64, d_min: float = 1.0, d_max: float = 100.0,
                 logvar_clamp: float = 10.0, ray_input: bool = False,
                 init_depth: float | None = None):
        super().__init__()
        self.ray_input = ray_input
        cin = c + (RAY_CHANNELS if ray_input else 0)
        self.depth = mlp(cin, bins, c)
        self.unc = mlp(cin, 1, c)
        self.logvar_clamp = logvar_clamp
        self.register_buffer("bins", torch.exp(torch.linspace(math.log(d_min), math.log(d_max),
                                                              bins)), persistent=False)
        if init_depth is not None:   # start near a plausible scale (ModelConfig.depth_init_m)
            with torch.no_grad():
                z = (self.bins.log() - math.log(init_depth)) / INIT_LOG_SIGMA
                self.depth[-1].bias.copy_(-0.5 * z ** 2)

    def forward(self, feats: torch.Tensor, rays: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, h, w) [+ rays (B or 1, 2, h, w)] -> depth (B, 1, h, w) metres, log-variance."""
        if self.ray_input:
            if rays is None:
                raise ValueError("this structure head reads ray elevations: pass rays")
            feats = torch.cat([feats, rays.expand(feats.shape[0], -1, -1, -1)], 1)
        prob = self.depth(feats).softmax(dim=1)
        depth = torch.einsum("bdhw,d->bhw", prob, self.bins)[:, None]
        logvar = self.unc(feats).clamp(-self.logvar_clamp, self.logvar_clamp)
        return depth, logvar


class SemanticHead(nn.Module):
    def __init__(self, c: int, embed_dim: int = 8, zero_bias: bool = False,
                 center: bool = False):
        super().__init__()
        self.center = center   # ModelConfig.embed_center
        self.sem = mlp(c, embed_dim, c)
        self.rel = mlp(c, 1, c)
        if zero_bias:   # ModelConfig.embed_zero_bias
            for conv in (self.sem[0], self.sem[-1]):
                nn.init.zeros_(conv.bias)

    def forward(self, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, h, w) -> embedding (B, E, h, w), reliability logits (B, 1, h, w)."""
        emb = self.sem(feats)
        if self.center:   # each map's mean embedding removed: no direction shared by all pixels
            emb = emb - emb.mean(dim=(-2, -1), keepdim=True)
        return emb, self.rel(feats)
