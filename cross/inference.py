"""Inference: argmax over pose hypotheses (paper eq. 21), exhaustively or coarse-to-fine.

Both searches take a `score_fn(poses (B, K, 3)) -> scores (B, K)` so they run on the model
(`model_score_fn`) or on anything else (tests score synthetic graphs with it).

- `search_exhaustive`: one (x, y, yaw) grid around the centre; returns the best pose and the
  score map (B, n_xy, n_xy, n_yaw) (axes x, y, yaw; see `cross.hypotheses` for the order).
- `search_c2f`: a coarse grid over the whole range, then `levels` finer grids spanning +-1
  step of the level before around each of its `topk` best hypotheses. Returns the best pose
  over all levels and every level's hypotheses and scores (the coarse score map first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import torch

from .config import SearchConfig
from .hypotheses import apply_offsets, grid_offsets, grid_hypotheses, grid_step

ScoreFn = Callable[[torch.Tensor], torch.Tensor]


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


def search_c2f(score_fn: ScoreFn, centre: torch.Tensor, max_xy: float, max_yaw: float,
               coarse_xy: int = 9, coarse_yaw: int = 33, fine_xy: int = 5, fine_yaw: int = 5,
               levels: int = 2, topk: int = 3) -> SearchResult:
    """Coarse-to-fine search around `centre` (B, 3); radians inside."""
    B = centre.shape[0]
    hyps = grid_hypotheses(centre, coarse_xy, coarse_yaw, max_xy, max_yaw)
    scores = score_fn(hyps)
    out = [(hyps, scores)]
    step_xy = grid_step(coarse_xy, max_xy)
    step_yaw = grid_step(coarse_yaw, max_yaw, is_yaw=True)
    for _ in range(levels):
        k = min(topk, scores.shape[1])
        idx = scores.topk(k, dim=1).indices
        seeds = hyps.gather(1, idx[..., None].expand(-1, -1, 3))                # (B, k, 3)
        nx = fine_xy if step_xy > 0 else 1
        ny = fine_yaw if step_yaw > 0 else 1
        off = grid_offsets(nx, ny, step_xy, step_yaw, centre.device, centre.dtype)   # (F, 3)
        hyps = apply_offsets(seeds.reshape(B * k, 3), off).reshape(B, -1, 3)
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
                      cfg.c2f_topk)


@torch.no_grad()
def localize(model, batch: dict, cfg: SearchConfig = SearchConfig(),
             centre: torch.Tensor | None = None, prep=None) -> SearchResult:
    """Localize every sample of `batch` around `centre` (default: batch['pose_init']).

    `prep`: an already prepared (possibly modified, e.g. oracle-swapped) `model.prepare(batch)`.
    A model with `cfg.regression` regresses the pose instead (`cross.regression`).
    """
    prep = model.prepare(batch) if prep is None else prep
    centre = batch["pose_init"] if centre is None else centre
    if getattr(getattr(model, "cfg", None), "regression", False):
        from .regression import localize_regression   # it builds on this module
        return localize_regression(model, prep, centre, cfg)
    return search(model_score_fn(model, prep, cfg.chunk_size), centre, cfg)
