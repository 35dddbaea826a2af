"""Reliable ground-view nodes (paper Sec. 3.2): NMS + top-N/4 per scale on R_g^l.

For every DPT level l in (1, 2, 4, 8) with maps of h x w pixels:
- non-maximum suppression on the reliability map with radius r = max(1, h // 64) (or the
  configured radius): a pixel survives if it equals the maximum of its (2r+1)^2 window
  (equirect maps wrap horizontally, so the window does too);
- a border of `border` map pixels (default: r) is excluded (left/right too for pinhole only);
- the N/4 best survivors are kept. If fewer survive, the best suppressed non-border pixels fill
  up, then border pixels, then pixels marked far (optional: predicted beyond a horizontal
  range, such as sky, which no tile can confirm): every image gets exactly N nodes (needs
  h w >= N/4);
- a node at map pixel (i, j) sits at the pixel centre ((j + 0.5) l, (i + 0.5) l) of the full
  image (SPEC convention), and samples its scale's embedding, reliability and depth exactly
  there (a gather: the node is at a map pixel centre, where bilinear sampling is the value).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass
class Nodes:
    """A batch of ground-view spatial graphs G_g (N nodes each)."""

    uv: torch.Tensor     # (B, N, 2) full-resolution pixel coordinates (u right, v down)
    emb: torch.Tensor    # (B, N, E) semantic embedding s_i
    rel: torch.Tensor    # (B, N) reliability logit r_i
    depth: torch.Tensor  # (B, N) metric depth d_i (z-depth pinhole, range equirect)
    scale: torch.Tensor  # (N,) long: which level (0..3 for strides 1, 2, 4, 8) it came from

    def index(self, idx: torch.Tensor) -> "Nodes":
        return Nodes(self.uv[idx], self.emb[idx], self.rel[idx], self.depth[idx], self.scale)


def nms_peaks(rel: torch.Tensor, radius: int, wrap: bool = False) -> torch.Tensor:
    """(B, 1, h, w) -> bool (B, 1, h, w): pixels equal to the max of their (2r+1)^2 window."""
    if radius <= 0:
        return torch.ones_like(rel, dtype=torch.bool)
    x = rel
    if wrap:
        x = F.pad(x, (radius, radius, 0, 0), mode="circular")
        pooled = F.max_pool2d(x, 2 * radius + 1, stride=1, padding=(radius, 0))
    else:
        pooled = F.max_pool2d(x, 2 * radius + 1, stride=1, padding=radius)
    return rel >= pooled


def border_mask(h: int, w: int, border: int, wrap: bool, device) -> torch.Tensor:
    """(h, w) bool, True inside the allowed region."""
    m = torch.zeros(h, w, dtype=torch.bool, device=device)
    bw = 0 if wrap else border
    m[border: h - border, bw: w - bw] = True
    return m


def select_nodes(emb_maps: list[torch.Tensor], rel_maps: list[torch.Tensor],
                 depth_maps: list[torch.Tensor], image_size: tuple[int, int], num_nodes: int,
                 radius: int | None = None, border: int | None = None,
                 wrap: bool = False, far_maps: list[torch.Tensor] | None = None,
                 blind_maps: list[torch.Tensor] | None = None) -> Nodes:
    """Pick N/4 nodes per level and sample their embedding, reliability and depth.

    emb_maps[l]: (B, E, h_l, w_l); rel_maps[l], depth_maps[l]: (B, 1, h_l, w_l);
    image_size: (H, W) of the full-resolution ground image. far_maps[l] (B, 1, h_l, w_l) bool,
    optional: pixels to pick only when nothing else is left (ModelConfig.node_max_range_m:
    predicted beyond the range, e.g. sky). blind_maps[l] (B or 1, 1, h_l, w_l) bool, optional:
    pixels the camera does not see (a fisheye's corners), picked after everything else.
    Returns `Nodes` with N nodes.
    """
    H, W = image_size
    per = num_nodes // len(rel_maps)
    uvs, embs, rels, depths, scales = [], [], [], [], []
    for level, (emb, rel, depth) in enumerate(zip(emb_maps, rel_maps, depth_maps)):
        B, E, h, w = emb.shape
        if h * w < per:
            raise ValueError(f"level {level} map {h}x{w} has fewer than N/4 = {per} pixels")
        r = max(1, h // 64) if radius is None else radius
        b = r if border is None else border
        with torch.no_grad():
            key = rel.detach().float()
            peaks = nms_peaks(key, r, wrap)[:, 0]
            inside = border_mask(h, w, b, wrap, rel.device)[None]
            # rank: peaks inside > other pixels inside > border pixels > far pixels, each by
            # reliability
            key = key[:, 0] - 1e6 * (~peaks).float() - 2e6 * (~inside).float()
            if far_maps is not None:
                key = key - 4e6 * far_maps[level][:, 0].float()
            if blind_maps is not None:
                key = key - 8e6 * blind_maps[level][:, 0].float()
            idx = key.flatten(1).topk(per, dim=1).indices            # (B, per)
        i, j = idx // w, idx % w
        sy, sx = H / h, W / w
        uvs.append(torch.stack([(j + 0.5) * sx, (i + 0.5) * sy], dim=-1).to(emb.dtype))
        embs.append(emb.flatten(2).gather(2, idx[:, None].expand(-1, E, -1)).transpose(1, 2))
        rels.append(rel.flatten(2).gather(2, idx[:, None])[:, 0])
        depths.append(depth.flatten(2).gather(2, idx[:, None])[:, 0])
        scales.append(torch.full((per,), level, dtype=torch.long, device=emb.device))
    return Nodes(torch.cat(uvs, 1), torch.cat(embs, 1), torch.cat(rels, 1), torch.cat(depths, 1),
                 torch.cat(scales))


def node_pixels(uv: torch.Tensor, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, 2) pixel positions -> rows, cols (B, N) long of the pixels containing them."""
    col = uv[..., 0].floor().long().clamp(0, width - 1)
    row = uv[..., 1].floor().long().clamp(0, height - 1)
    return row, col


def sample_at_nodes(image: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Value of a label / depth image (B, H, W) at the pixels containing uv (B, N, 2) -> (B, N)."""
    B, H, W = image.shape
    row, col = node_pixels(uv, W, H)
    return image.flatten(1).gather(1, row * W + col)
