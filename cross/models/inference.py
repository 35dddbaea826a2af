"""Inference: argmax over pose hypotheses (paper eq. 21), exhaustively or coarse-to-fine.

Both searches take a `score_fn(poses (B, K, 3)) -> scores (B, K)` so they run on the model
(`model_score_fn`) or on anything else (tests score synthetic graphs with it).

- `search_exhaustive`: one (x, y, yaw) grid around the centre; returns the best pose and the
  score map (B, n_xy, n_xy, n_yaw) (axes x, y, yaw; see `cross.models.hypotheses` for the order).
- `search_c2f`: a coarse grid over the whole range, then `levels` finer grids spanning +-1
  step of the level before (kept inside the range) around each of its `topk` best hypotheses
  (optionally the first level around the `topk` best local maxima of the coarse map:
  `coarse_peaks`). Returns the best pose over all levels and every level's hypotheses and
  scores (the coarse score map first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import torch
import torch.nn.functional as F

from cross.config import SearchConfig
from cross.data.batch import Batch
from cross.models.hypotheses import (
    FULL_CIRCLE, apply_offsets, clamp_to_box, grid_hypotheses, grid_offsets, grid_step,
)

ScoreFn = Callable[[torch.Tensor], torch.Tensor]

# Bumped whenever the same SearchConfig can answer differently: experiments record it with their
# test metrics and re-evaluate finished runs whose record holds an older one (or none).
# 1: the search up to 88a6936; 2: c2f's finer levels kept inside the prior's box (c2f_clamp).
SEARCH_VERSION = 2


@dataclass
class SearchResult:
    pose: torch.Tensor         # (B, 3) best (x, y, yaw)
    score: torch.Tensor        # (B,) its score
    hypotheses: torch.Tensor   # (B, K, 3) every hypothesis scored (all levels for c2f)
    scores: torch.Tensor       # (B, K)
    score_map: torch.Tensor    # exhaustive: (B, n_xy, n_xy, n_yaw); c2f: the coarse level's
    levels: list[tuple[torch.Tensor, torch.Tensor]] = field(default_factory=list)


def _best(hyps: torch.Tensor, scores: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    s, k = scores.max(dim=1)
    return hyps.gather(1, k[:, None, None].expand(-1, 1, 3))[:, 0], s


def search_exhaustive(score_fn: ScoreFn, centre: torch.Tensor, n_xy: int, n_yaw: int,
                      max_xy: float, max_yaw: float) -> SearchResult:
    """Argmax of `score_fn` over the grid around `centre` (B, 3). max_yaw in radians."""
    hyps = grid_hypotheses(centre, n_xy, n_yaw, max_xy, max_yaw)
    scores = score_fn(hyps)
    pose, s = _best(hyps, scores)
    smap = scores.view(-1, n_xy, n_xy, n_yaw)
    return SearchResult(pose, s, hyps, scores, smap, [(hyps, scores)])


def coarse_peaks(score_map: torch.Tensor, k: int, wrap_yaw: bool) -> torch.Tensor:
    """Flat indices (B, k) of the k best local maxima of a score map (B, n_xy, n_xy, n_yaw).

    A local maximum is at least every neighbour of its 3 x 3 x 3 window (yaw wraps around on a
    full-circle grid). Maps with fewer than k maxima fill up with the best other cells, so the
    seeds of a coarse-to-fine search sit in k different basins of the score whenever there are.
    """
    B, nx, ny, nyaw = score_map.shape
    x = score_map[:, None]
    if wrap_yaw and nyaw > 2:
        x = F.pad(x, (1, 1, 0, 0, 0, 0), mode="circular")
        pad_yaw = 0
    else:
        pad_yaw = 1 if nyaw > 1 else 0
    kernel = (3, 3, 3 if nyaw > 1 else 1)
    pooled = F.max_pool3d(x, kernel, stride=1, padding=(1, 1, pad_yaw))[:, 0]
    peak = score_map >= pooled
    flat = score_map.flatten(1)
    span = (flat.max(1, keepdim=True).values - flat.min(1, keepdim=True).values) + 1.0
    key = flat - span * (~peak.flatten(1)).to(flat.dtype)   # every peak ranks above non-peaks
    return key.topk(min(k, flat.shape[1]), dim=1).indices


def search_c2f(score_fn: ScoreFn, centre: torch.Tensor, max_xy: float, max_yaw: float,
               coarse_xy: int = 9, coarse_yaw: int = 33, fine_xy: int = 5, fine_yaw: int = 5,
               levels: int = 2, topk: int = 3, peaks: bool = False,
               clamp: bool = True) -> SearchResult:
    """Coarse-to-fine search around `centre` (B, 3); radians inside.

    peaks: seed the first refinement with the `topk` best local maxima of the coarse map
    (`coarse_peaks`) instead of its `topk` best cells, which often crowd one basin.
    clamp: keep the finer levels inside the box (+-max_xy, +-max_yaw) the coarse grid spans
    (`clamp_to_box`); False lets a level around a border seed step up to one step of the level
    before beyond it (the search before 2026-12-24: on kitti-like's unseen town 41 % of its
    +-10 deg answers lay outside the box, docs/recipe.md).
    """
    B = centre.shape[0]
    hyps = grid_hypotheses(centre, coarse_xy, coarse_yaw, max_xy, max_yaw)
    scores = score_fn(hyps)
    out = [(hyps, scores)]
    step_xy = grid_step(coarse_xy, max_xy)
    step_yaw = grid_step(coarse_yaw, max_yaw, is_yaw=True)
    for level in range(levels):
        k = min(topk, scores.shape[1])
        if peaks and level == 0:
            full = coarse_yaw > 1 and max_yaw >= FULL_CIRCLE
            idx = coarse_peaks(scores.view(B, coarse_xy, coarse_xy, coarse_yaw), k, full)
        else:
            idx = scores.topk(k, dim=1).indices
        seeds = hyps.gather(1, idx[..., None].expand(-1, -1, 3))                # (B, k, 3)
        nx = fine_xy if step_xy > 0 else 1
        ny = fine_yaw if step_yaw > 0 else 1
        off = grid_offsets(nx, ny, step_xy, step_yaw, centre.device, centre.dtype)   # (F, 3)
        hyps = apply_offsets(seeds.reshape(B * k, 3), off).reshape(B, -1, 3)
        if clamp:
            hyps = clamp_to_box(hyps, centre, max_xy, max_yaw)
        scores = score_fn(hyps)
        out.append((hyps, scores))
        step_xy = grid_step(nx, step_xy)
        step_yaw = grid_step(ny, step_yaw)
    all_h = torch.cat([h for h, _ in out], 1)
    all_s = torch.cat([s for _, s in out], 1)
    pose, s = _best(all_h, all_s)
    return SearchResult(pose, s, all_h, all_s, out[0][1].view(B, coarse_xy, coarse_xy,
                                                              coarse_yaw), out)


def model_score_fn(model, prep, chunk_size: int = 4096) -> ScoreFn:
    return lambda poses: model.score(prep, poses, chunk_size)[0]


def search(score_fn: ScoreFn, centre: torch.Tensor, cfg: SearchConfig) -> SearchResult:
    """The search `cfg.search` names (exhaustive or c2f) around `centre` (B, 3)."""
    if cfg.search == "exhaustive":
        return search_exhaustive(score_fn, centre, cfg.n_xy, cfg.n_yaw, cfg.max_xy_m,
                                 cfg.max_yaw_rad)
    return search_c2f(score_fn, centre, cfg.max_xy_m, cfg.max_yaw_rad, cfg.c2f_coarse_xy,
                      cfg.c2f_coarse_yaw, cfg.c2f_fine_xy, cfg.c2f_fine_yaw, cfg.c2f_levels,
                      cfg.c2f_topk, cfg.c2f_peaks, cfg.c2f_clamp)


@torch.no_grad()
def localize(model, batch: Batch, cfg: SearchConfig = SearchConfig(),
             centre: torch.Tensor | None = None, prep=None) -> SearchResult:
    """Localize every sample of `batch` around `centre` (default: batch.pose_init).

    `prep`: an already prepared (possibly modified, e.g. oracle-swapped) `model.prepare(batch)`.
    The search is the model's `model.objective` (cross/models/objectives.py): the hypothesis
    search for CROSS, the regressed pose for the regression ablations.
    """
    return model.localize(batch, cfg, centre, prep)
