"""Hypothesis ranking losses (paper Sec. 3.5) and the monocular-guided loss.

Logits are matching scores times the learnable 1 / tau (`CrossModel.logit_scale`, init
1 / 0.07). The NLL of eqs. 15-17 is a cross-entropy over the candidates:

- full:      candidates = the ground-truth hypothesis and K perturbations of it.
             Grid mode: the (x, y, yaw) grid centred on the true pose, label = its centre
             (so the grid holds H* and K = n_xy^2 n_yaw - 1 negatives, as the authors' code).
             `jitter_xy` / `jitter_yaw` shift each sample's grid by up to half a step (the
             cells at H*'s translation, H* and its turns in place, stay exact), so negatives
             cover every offset over training.
             Random mode: H* first, then `n_random` uniform perturbations, label 0.
             With `soft_target_xy_m` / `soft_target_yaw_deg` the target is a Gaussian over the
             candidates around H* (`soft_targets`) instead of the one-hot label (not the paper:
             it sets the width of the score's basin, docs/recipe.md).
- weak_2dof: hypotheses around the NOISY translation with yaw candidates around the TRUE yaw
             (the centre (x~, y~, yaw*) - true x, y are never read); scores (B, Kxy, Kyaw) are
             max-pooled over translation; label = the zero yaw offset. `jitter_xy` shifts
             each sample's translation grid by up to half a step (the truth is not on it).
- weak_3dof: for every pair (ground i, satellite j) the hypotheses around satellite j's noisy
             pose are scored with ground i's nodes, max-pooled to m_ij; row-wise cross-entropy
             over j with label i. The true pose is never read.
- mono:      c = exp(-sigma), g = log d_pred - log d_prior, mu = sum c g / sum c (per image),
             L = sum c (g - mu)^2 + sum sigma, on every scale (prior area-averaged to it).

Reductions (`LossConfig.reduction`): the paper writes sums; `mean` (default) averages over
pixels (mono), scales (mono) and the batch (all terms) so the loss is independent of the
image size and batch; `sum` reproduces the paper's sums (over pixels, scales and the batch).
`per_scale_terms` adds the authors' extra terms: one ranking loss per scale, with weights
softmaxed over that scale's nodes, to the combined one (`per_scale_sqrt_radius`: in full
supervision each scale's term uses its own grid with radii times sqrt(stride), as the authors).
"""

from __future__ import annotations

import dataclasses
import math

import torch
import torch.nn.functional as F

from cross.config import HypothesisConfig, LossConfig
from cross.data.batch import Batch, hide_unsupervised
from cross.models.dpt import OUT_STRIDES as SCALE_STRIDES
from cross.models.hypotheses import (
    FULL_CIRCLE, RowSlice, apply_offsets, axis_offsets, centre_index, grid_hypotheses,
    grid_offsets, grid_step, mirror_pose, outside_band_hypotheses, outside_box_hypotheses,
    random_hypotheses, uniform_rows, yaw_offsets,
)
from cross.models.inference import search_c2f
from simworld.geometry import wrap_rad


def nll_rank(logits: torch.Tensor, target: torch.Tensor, reduction: str = "mean") -> torch.Tensor:
    """-log softmax(logits)[target]: logits (B, M), target (B,) long."""
    return F.cross_entropy(logits, target, reduction=reduction)


def rank_full(m: torch.Tensor, label: int | torch.Tensor, scale, reduction: str = "mean",
              soft: torch.Tensor | None = None):
    """Full supervision: m (B, K) scores incl. the ground truth at index `label`.
    soft (B, K): a target distribution over the candidates instead of the one-hot label."""
    if soft is not None:
        return F.cross_entropy(m * scale, soft, reduction=reduction)
    target = torch.as_tensor(label, device=m.device).expand(m.shape[0]).long()
    return nll_rank(m * scale, target, reduction)


def soft_targets(poses: torch.Tensor, truth: torch.Tensor, sigma_xy_m: float,
                 sigma_yaw_rad: float) -> torch.Tensor:
    """Gaussian target over candidates: poses (B, K, 3), truth (B, 3) -> q (B, K), rows sum
    to 1, q_k ~ exp(-|dxy|^2 / 2 sigma_xy^2 - wrap(dyaw)^2 / 2 sigma_yaw^2)."""
    d = poses - truth[:, None]
    dyaw = wrap_rad(d[..., 2])
    logq = -0.5 * (d[..., :2].square().sum(-1) / sigma_xy_m ** 2 + dyaw.square() / sigma_yaw_rad ** 2)
    return logq.softmax(-1)


def pool_logits(m: torch.Tensor, scale, dim: int, pool: str = "max") -> torch.Tensor:
    """The weak losses' pooling of scores m over the unknown pose dimension `dim`, as logits:
    'max' is the paper's max-pool, max_k m_k / tau; 'marginal' sums the likelihood over the
    pooled hypotheses, log sum_k exp(m_k / tau) (its smooth form: every hypothesis gets the
    gradient of its softmax share instead of the arg-max taking it all)."""
    if pool == "max":
        return m.max(dim=dim).values * scale
    if pool == "marginal":
        return torch.logsumexp(m * scale, dim=dim)
    raise ValueError(f"unknown weak pool {pool!r}: expected 'max' or 'marginal'")


def rank_2dof(m: torch.Tensor, label: int, scale, reduction: str = "mean", pool: str = "max",
              extra: list[torch.Tensor] = ()):
    """2-DoF weak: m (B, K_trans, K_yaw); pooled over translation (`pool_logits`), label =
    true-yaw column. extra: (B, K') scores, each pooled into one more negative candidate."""
    target = torch.full((m.shape[0],), label, dtype=torch.long, device=m.device)
    logits = torch.cat([pool_logits(m, scale, 1, pool)]
                       + [pool_logits(e, scale, -1, pool)[:, None] for e in extra], 1)
    return nll_rank(logits, target, reduction)


def rank_3dof(m: torch.Tensor, scale, reduction: str = "mean",
              extra: list[torch.Tensor] = (), pool: str = "max"):
    """3-DoF weak: m (B_ground, B_sat, K); m_ij pooled over k (`pool_logits`); row i's label is
    the aligned pair i. extra: [(B_ground, M, K')], more misaligned candidates per row (pooled
    too)."""
    logits = torch.cat([pool_logits(m, scale, -1, pool)]
                       + [pool_logits(e, scale, -1, pool) for e in extra], 1)
    target = torch.arange(m.shape[0], device=m.device)
    return nll_rank(logits, target, reduction)


def downsample_prior(prior: torch.Tensor, size: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Area-average a (B, 1, H, W) prior to `size` (an exact integer stride).

    Invalid pixels (<= 0 or non-finite) are left out; an output pixel is valid only if all its
    inputs are. Returns (prior (B, 1, h, w), valid bool (B, 1, h, w)).
    """
    valid = torch.isfinite(prior) & (prior > 0)
    p = torch.where(valid, prior, torch.zeros_like(prior))
    H, W = prior.shape[-2:]
    h, w = size
    if (h, w) == (H, W):
        return p, valid
    if H % h or W % w:
        raise ValueError(f"prior {H}x{W} does not divide into {h}x{w}")
    k = (H // h, W // w)
    frac = F.avg_pool2d(valid.to(p.dtype), k)
    mean = F.avg_pool2d(p, k) / frac.clamp_min(1e-12)
    ok = frac > 1.0 - 1e-6
    return torch.where(ok, mean, torch.zeros_like(mean)), ok


def mono_loss(depth: torch.Tensor, logvar: torch.Tensor, prior: torch.Tensor,
              valid: torch.Tensor | None = None, reduction: str = "mean",
              scale_weight: float = 0.0) -> torch.Tensor:
    """Monocular-guided loss of one scale (eqs. 18-20).

    depth, logvar, prior: (B, 1, h, w) (prior of arbitrary scale); valid: bool, same shape.
    Per image b: c = exp(-sigma), g = log depth - log prior, mu_b = sum c g / sum c,
    L_b = sum c (g - mu_b)^2 + sum sigma over valid pixels. `mean`: L_b divided by the valid
    pixel count, then averaged over images with any valid pixel; `sum`: summed over both.
    scale_weight beta > 0 adds beta mu_b^2 per valid pixel (LossConfig.mono_scale_weight): a
    pull of the log-scale towards the prior's, right on average for a prior that is metric up
    to a per-image error (not in the paper, whose loss ignores the prior's scale).
    """
    if valid is None:
        valid = torch.isfinite(prior) & (prior > 0)
    B = depth.shape[0]
    v = valid.reshape(B, -1).to(depth.dtype)
    sigma = logvar.reshape(B, -1)
    c = torch.exp(-sigma) * v
    safe = torch.where(valid, prior, torch.ones_like(prior)).reshape(B, -1)
    g = (torch.log(depth.reshape(B, -1).clamp_min(1e-6)) - torch.log(safe)) * v
    mu = (c * g).sum(1) / c.sum(1).clamp_min(1e-12)
    n = v.sum(1)
    per_image = (c * (g - mu[:, None]) ** 2).sum(1) + (sigma * v).sum(1)
    if scale_weight > 0:
        per_image = per_image + scale_weight * n * mu ** 2
    if reduction == "sum":
        return per_image.sum()
    has = n > 0
    if not has.any():
        return depth.sum() * 0.0
    return (per_image[has] / n[has]).mean()


def mono_loss_multiscale(depths: list[torch.Tensor], logvars: list[torch.Tensor],
                         prior: torch.Tensor, reduction: str = "mean",
                         scale_weight: float = 0.0) -> torch.Tensor:
    """`mono_loss` on every scale (prior area-averaged to each); mean (or sum) over scales."""
    terms = []
    for d, s in zip(depths, logvars):
        p, ok = downsample_prior(prior, d.shape[-2:])
        terms.append(mono_loss(d, s, p, ok, reduction, scale_weight))
    total = torch.stack(terms).sum()
    return total if reduction == "sum" else total / len(terms)


def _check_centred(h: HypothesisConfig) -> None:
    if h.n_xy % 2 == 0:
        raise ValueError("hypotheses.n_xy must be odd so the grid holds the centre translation")
    if h.n_yaw % 2 == 0 and not (h.n_yaw > 1 and h.max_yaw_rad >= FULL_CIRCLE):
        raise ValueError("hypotheses.n_yaw must be odd (or span the full circle) so the grid "
                         "holds the centre yaw")


def grid_shift(h: HypothesisConfig, B: int, generator: "torch.Generator | RowSlice | None",
               device, dtype) -> torch.Tensor:
    """(B, 3) per-sample shift of h's grid: uniform within +-half a step in x and y with
    `h.jitter_xy`, in yaw with `h.jitter_yaw` (0 on an axis that does not jitter)."""
    if generator is None:
        raise ValueError("a jittered grid needs a seeded torch.Generator")
    u = uniform_rows(generator, B, 3) - 0.5                        # (B, 3) in [-0.5, 0.5)
    step = torch.tensor([grid_step(h.n_xy, h.max_xy_m) * h.jitter_xy,
                         grid_step(h.n_xy, h.max_xy_m) * h.jitter_xy,
                         grid_step(h.n_yaw, h.max_yaw_rad, is_yaw=True) * h.jitter_yaw],
                        dtype=torch.float64)
    return (u * step).to(device=device, dtype=dtype)


def translation_yaw_hypotheses(centre: torch.Tensor, h: HypothesisConfig,
                               generator: torch.Generator | None) -> torch.Tensor:
    """(B, 3) -> (B, K_trans, K_yaw, 3): translations (grid or random) x the yaw grid.

    With `h.jitter_xy` the translation grid of each sample moves by a uniform draw within
    +-half a step in x and y (`generator` required; a probe: measured, it keeps the ranking at
    chance where the fixed grid learns, docs/recipe.md, so no shipped config uses it)."""
    B, dev, dt = centre.shape[0], centre.device, centre.dtype
    yaw = yaw_offsets(h.n_yaw, h.max_yaw_rad, dev, dt)
    if h.mode == "grid":
        xy = axis_offsets(h.n_xy, h.max_xy_m, dev, dt)
        t = torch.stack(torch.meshgrid(xy, xy, indexing="ij"), -1).reshape(1, -1, 2).expand(B, -1, -1)
        if h.jitter_xy:   # (jitter_yaw is refused here by TrainConfig: the yaw is the label)
            t = t + grid_shift(h, B, generator, dev, dt)[:, None, :2]
    else:
        if generator is None:
            raise ValueError("random hypotheses need a seeded torch.Generator")
        u = uniform_rows(generator, B, h.n_random, 2)
        t = ((2 * u - 1) * h.max_xy_m).to(dev, dt)
        t[:, 0] = 0.0  # keep the noisy translation itself
    Kt, Ky = t.shape[1], yaw.shape[0]
    off = torch.cat([t[:, :, None].expand(B, Kt, Ky, 2),
                     yaw.view(1, 1, Ky, 1).expand(B, Kt, Ky, 1)], -1)
    return apply_offsets(centre, off.reshape(B, Kt * Ky, 3)).view(B, Kt, Ky, 3)


def outside_scores(model, prep, centre: torch.Tensor, cfg: LossConfig,
                   generator: "torch.Generator | RowSlice | None", true_yaw: bool):
    """The aligned pairs' scores at `cfg.weak_outside_negatives` poses on their own tile
    outside the +-hypotheses.max_xy_m square around centre (B, 3) (`outside_box_hypotheses`;
    true_yaw: at centre's yaw, the 2-DoF label, instead of any yaw): ([(B, K')], [(B, K', L)]),
    -inf for a row whose tile has no such place; empty lists when the option is off."""
    k = cfg.weak_outside_negatives
    if not k:
        return [], []
    if generator is None:
        raise ValueError("weak_outside_negatives needs a seeded generator for its draws")
    t = prep.target
    poses, ok = outside_box_hypotheses(centre, t.center, t.mpp * (t.size / 2.0),
                                       cfg.hypotheses.max_xy_m, k, generator)
    if true_yaw:
        poses = torch.cat([poses[..., :2], centre[:, None, 2:].expand(-1, k, 1)], -1)
    m, ml = model.score(prep, poses, cfg.chunk_size, cfg.checkpoint_chunks)
    none = torch.tensor(float("-inf"), dtype=m.dtype, device=m.device)
    return [torch.where(ok[:, None], m, none)], [torch.where(ok[:, None, None], ml, none)]


def yaw_band_scores(model, prep, centre: torch.Tensor, cfg: LossConfig,
                    generator: "torch.Generator | RowSlice | None"):
    """The aligned pairs' scores at `cfg.weak_yaw_negatives` poses inside the
    +-hypotheses.max_xy_m square around centre (B, 3) with a yaw outside the
    +-hypotheses.max_yaw_deg band around its yaw (`outside_band_hypotheses`):
    ([(B, K')], [(B, K', L)]); empty lists when the option is off."""
    k = cfg.weak_yaw_negatives
    if not k:
        return [], []
    if generator is None:
        raise ValueError("weak_yaw_negatives needs a seeded generator for its draws")
    h = cfg.hypotheses
    poses = outside_band_hypotheses(centre, h.max_xy_m, h.max_yaw_rad, k, generator)
    m, ml = model.score(prep, poses, cfg.chunk_size, cfg.checkpoint_chunks)
    return [m], [ml]


def hypotheses_around(centre: torch.Tensor, h, generator: torch.Generator | None) -> torch.Tensor:
    """(B, K, 3) hypotheses around centre (B, 3): h's regular grid (centre at centre_index), or
    the centre itself followed by h.n_random seeded perturbations."""
    if h.mode == "grid":
        return grid_hypotheses(centre, h.n_xy, h.n_yaw, h.max_xy_m, h.max_yaw_rad)
    if generator is None:
        raise ValueError("random hypotheses need a seeded torch.Generator")
    return torch.cat([centre[:, None], random_hypotheses(
        centre, h.n_random, h.max_xy_m, h.max_yaw_rad, generator)], 1)


def jittered_grid(centre: torch.Tensor, h: HypothesisConfig,
                  generator: "torch.Generator | RowSlice | None") -> torch.Tensor:
    """(B, 3) -> (B, K, 3): h's grid around centre shifted per sample by a uniform draw within
    +-half a step (x and y with `h.jitter_xy`, yaw with `h.jitter_yaw`). The cells of the
    centre translation stay unshifted: the centre cell (`centre_index`) is centre itself, the
    label, and the others are its turns in place (the 90 / 180 deg flips of symmetric streets
    are negatives at the exact position, as in the fixed grid)."""
    if not (h.jitter_xy or h.jitter_yaw):
        return grid_hypotheses(centre, h.n_xy, h.n_yaw, h.max_xy_m, h.max_yaw_rad)
    shift = grid_shift(h, centre.shape[0], generator, centre.device, centre.dtype)
    offsets = grid_offsets(h.n_xy, h.n_yaw, h.max_xy_m, h.max_yaw_rad, centre.device,
                           centre.dtype)
    poses = apply_offsets(centre + shift, offsets)
    start = centre_index(h.n_xy, h.n_yaw) - h.n_yaw // 2   # the centre translation's yaws
    column = slice(start, start + h.n_yaw)
    poses[:, column] = apply_offsets(centre, offsets[column])
    return poses


def local_hypotheses(centre: torch.Tensor, h: HypothesisConfig,
                     generator: torch.Generator | None) -> torch.Tensor:
    """(B, 3) -> (B, h.n_local + 3 h.n_local_turns, 3): uniform perturbations within
    +-local_xy_m, +-local_yaw_deg of centre, then h.n_local_turns of each of its quarter turns
    (yaw + 90, 180, 270 deg) in turn."""
    if generator is None:
        raise ValueError("local hypotheses need a seeded torch.Generator")
    yaw = math.radians(h.local_yaw_deg)
    out = [random_hypotheses(centre, h.n_local, h.local_xy_m, yaw, generator)]
    for k in (1, 2, 3) if h.n_local_turns else ():
        turned = torch.cat([centre[:, :2], wrap_rad(centre[:, 2:] + k * math.pi / 2)], 1)
        out.append(random_hypotheses(turned, h.n_local_turns, h.local_xy_m, yaw, generator))
    return torch.cat(out, 1)


def refined_best(score_fn, centre: torch.Tensor, h: HypothesisConfig, cfg: LossConfig,
                 translation_only: bool = False) -> torch.Tensor:
    """The best pose (N, 3) of a coarse-to-fine search around centre (N, 3) whose coarse
    level is h's grid (`LossConfig.weak_refine_levels`), found without gradient.
    translation_only: the yaw stays the centre's (a 2-DoF yaw column)."""
    with torch.no_grad():
        return search_c2f(score_fn, centre, h.max_xy_m, 0.0 if translation_only else h.max_yaw_rad,
                          h.n_xy, 1 if translation_only else h.n_yaw, 5, 5,
                          cfg.weak_refine_levels, cfg.weak_refine_topk, peaks=True).pose


def near_yaw_columns(label_column: torch.Tensor, cfg: LossConfig,
                     generator: "torch.Generator | RowSlice") -> torch.Tensor:
    """2-DoF weak: (B, Kt, 3) poses of the label's yaw column -> (B, Kt, n, 3) with n =
    `cfg.weak_near_yaws` yaws per sample, each the true yaw +- a uniform draw in
    `cfg.weak_near_yaw_deg` (sign and size drawn per sample and column), translations kept."""
    B, n = label_column.shape[0], cfg.weak_near_yaws
    if generator is None:
        raise ValueError("weak_near_yaws needs a generator for its draws")
    u = uniform_rows(generator, B, n, 2).to(label_column.device, label_column.dtype)
    lo, hi = (math.radians(d) for d in cfg.weak_near_yaw_deg)
    dyaw = torch.where(u[..., 0] < 0.5, -1.0, 1.0) * (lo + (hi - lo) * u[..., 1])   # (B, n)
    cols = label_column[:, :, None, :].expand(-1, -1, n, -1).clone()
    cols[..., 2] = wrap_rad(cols[..., 2] + dyaw[:, None, :])
    return cols


def training_loss(model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None = None,
                  prep=None) -> dict[str, torch.Tensor]:
    """The training objective of `model` for one batch: its `model.objective`
    (cross/models/objectives.py), `ranking_loss` for CROSS itself.

    Returns {'loss', 'rank', 'mono', 'logit_scale'} (scalars; 'loss' carries the gradient) and
    'nodes' (the batch's `Nodes`, for the trainer's health figures).
    `generator` is required for `hypotheses.mode == 'random'`.
    """
    return model.loss(batch, cfg, generator, prep)


def prepare_for_loss(model, batch: Batch, cfg: LossConfig, prep=None):
    """`model.prepare(batch)` (unless given) as a loss sees it: with `cfg.rank_trains_depth`
    False the node positions carry no gradient, so the pose term leaves depth to L_mono."""
    prep = model.prepare(batch) if prep is None else prep
    if not cfg.rank_trains_depth:
        prep = dataclasses.replace(prep, points_cam=prep.points_cam.detach())
    return prep


def ranking_loss(model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None = None,
                 prep=None) -> dict[str, torch.Tensor]:
    """L = L_rank + lambda L_mono (paper Sec. 3.4) for one batch; keys as `training_loss`."""
    batch = hide_unsupervised(batch, cfg.supervision)   # weak runs never see true x, y (yaw)
    prep = prepare_for_loss(model, batch, cfg, prep)
    scale = model.logit_scale()
    h, red = cfg.hypotheses, cfg.reduction
    score = lambda p, poses: model.score(p, poses, cfg.chunk_size, cfg.checkpoint_chunks)

    if cfg.supervision == "full":
        centre = batch.pose_true
        if not torch.isfinite(centre).all():
            raise ValueError("full supervision needs a finite pose_true for every sample")
        if h.mode == "grid":
            _check_centred(h)
        poses = (jittered_grid(centre, h, generator) if h.mode == "grid" else
                 hypotheses_around(centre, h, generator))
        if h.n_local or h.n_local_turns:
            poses = torch.cat([poses, local_hypotheses(centre, h, generator)], 1)
        label = centre_index(h.n_xy, h.n_yaw) if h.mode == "grid" else 0
        m, ml = score(prep, poses)
        target_of = lambda p: (soft_targets(p, centre, cfg.soft_target_xy_m,     # None: one-hot
                                            math.radians(cfg.soft_target_yaw_deg))
                               if cfg.soft_target else None)
        soft = target_of(poses)
        terms = [rank_full(m, label, scale, red, soft)]
        if cfg.per_scale_terms and cfg.per_scale_sqrt_radius and h.mode == "grid":
            for l, stride in enumerate(SCALE_STRIDES):
                if stride == 1:
                    terms.append(rank_full(ml[..., l], label, scale, red, soft))
                    continue
                r = math.sqrt(stride)
                poses_l = grid_hypotheses(centre, h.n_xy, h.n_yaw, h.max_xy_m * r,
                                          min(h.max_yaw_rad * r, math.pi))
                terms.append(rank_full(score(prep, poses_l)[1][..., l], label, scale, red,
                                       target_of(poses_l)))
        elif cfg.per_scale_terms:
            terms += [rank_full(ml[..., l], label, scale, red, soft) for l in range(ml.shape[-1])]

    elif cfg.supervision == "weak_2dof":
        _check_centred(h)
        init, true = batch.pose_init, batch.pose_true
        centre = torch.stack([init[:, 0], init[:, 1], true[:, 2]], -1)  # never the true x, y
        label = h.n_yaw // 2   # the true yaw's column: the grid's zero yaw offset
        if not torch.isfinite(centre).all():
            raise ValueError("2-DoF weak supervision needs pose_init and the true yaw")
        if cfg.weak_refine_levels:   # each yaw column's best translation, searched
            yaw = yaw_offsets(h.n_yaw, h.max_yaw_rad, centre.device, centre.dtype)
            columns = apply_offsets(centre, torch.stack(
                [torch.zeros_like(yaw), torch.zeros_like(yaw), yaw], -1))  # (B, Ky, 3)
            if cfg.weak_near_yaws:   # each searched too: beaten only by a precise alignment
                columns = torch.cat(
                    [columns, near_yaw_columns(columns[:, None, label], cfg, generator)[:, 0]], 1)
            B, Kt, Ky = centre.shape[0], 1, columns.shape[1]
            columns = columns.reshape(B * Ky, 3)
            rows = torch.arange(B, device=centre.device).repeat_interleave(Ky)
            pairs = prep.pair(rows, rows)
            best = refined_best(lambda p: model.score(pairs, p, cfg.chunk_size)[0], columns,
                                h, cfg, translation_only=True)
            m, ml = score(pairs, best[:, None])                         # (B Ky, 1)
            m, ml = m.view(B, Ky), ml.reshape(B, Ky, -1)                # Kt = 1 searched
        else:
            poses = translation_yaw_hypotheses(centre, h, generator)  # (B, Kt, Ky, 3)
            if cfg.weak_near_yaws:   # appended after the grid's columns, so the label stays
                poses = torch.cat([poses, near_yaw_columns(poses[:, :, label], cfg, generator)], 2)
            B, Kt, Ky, _ = poses.shape
            m, ml = score(prep, poses.reshape(B, Kt * Ky, 3))
        mo, mol = outside_scores(model, prep, centre, cfg, generator, true_yaw=True)
        terms = [rank_2dof(m.view(B, Kt, Ky), label, scale, red, cfg.weak_pool, mo)]
        if cfg.per_scale_terms:
            terms += [rank_2dof(ml[..., l].reshape(B, Kt, Ky), label, scale, red, cfg.weak_pool,
                                [e[..., l] for e in mol])
                      for l in range(ml.shape[-1])]

    elif cfg.supervision == "weak_3dof":
        init = batch.pose_init
        B = init.shape[0]
        gi = torch.arange(B, device=init.device).repeat_interleave(B)   # ground i
        tj = torch.arange(B, device=init.device).repeat(B)              # satellite j

        def pair_scores(pairs, centres, poses):
            """(P, K) and (P, K, L) scores of P pairs: the grid `poses` (P, K, 3), or with
            weak_refine_levels the one pose a search around `centres` (P, 3) found."""
            if cfg.weak_refine_levels:
                poses = refined_best(lambda p: model.score(pairs, p, cfg.chunk_size)[0],
                                     centres, h, cfg)[:, None]
            return score(pairs, poses)

        poses = hypotheses_around(init, h, generator)
        m, ml = pair_scores(prep.pair(gi, tj), init[tj], poses[tj])   # (B B, K), (B B, K, L)
        m, ml = m.view(B, B, *m.shape[1:]), ml.view(B, B, *ml.shape[1:])
        extra, extra_l = [], []   # (B, 1, K') and (B, 1, K', L) more candidates per row
        if cfg.weak_mirror_negatives:   # ground i against its own tile mirrored east-west
            mirrored = dataclasses.replace(prep, target=prep.target.mirrored())
            mirror_init = mirror_pose(init, prep.target.center)
            mm, mml = pair_scores(mirrored, mirror_init, hypotheses_around(mirror_init, h, generator))
            extra, extra_l = [mm[:, None]], [mml[:, None]]
        mo, mol = outside_scores(model, prep, init, cfg, generator, true_yaw=False)
        my, myl = yaw_band_scores(model, prep, init, cfg, generator)
        extra += [e[:, None] for e in mo + my]
        extra_l += [e[:, None] for e in mol + myl]
        terms = [rank_3dof(m, scale, red, extra, cfg.weak_pool)]
        if cfg.per_scale_terms:
            terms += [rank_3dof(ml[..., l], scale, red, [e[..., l] for e in extra_l],
                                cfg.weak_pool)
                      for l in range(ml.shape[-1])]
    else:  # pragma: no cover - the config validates the choice
        raise ValueError(f"unknown supervision {cfg.supervision!r}")

    return combine_terms(terms, prep, batch, cfg, red, scale)


def combine_terms(terms: list[torch.Tensor], prep, batch: Batch, cfg: LossConfig, red: str,
                  scale: torch.Tensor) -> dict[str, torch.Tensor]:
    """L = sum of the ranking terms + lambda * L_mono (when the batch has a prior)."""
    rank = torch.stack(terms).sum()
    prior = batch.mono_prior
    if prior is not None and cfg.mono_weight > 0:
        mono = mono_loss_multiscale(prep.ground.depth, prep.ground.logvar, prior, red,
                                    cfg.mono_scale_weight)
    else:
        mono = rank.new_zeros(())
    loss = rank + cfg.mono_weight * mono
    return {"loss": loss, "rank": rank.detach(), "mono": mono.detach(),
            "logit_scale": scale.detach(), "nodes": prep.nodes}
