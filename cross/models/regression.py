"""Localization ablations without hypothesis ranking: the pose is regressed (docs/ablations.md).

`model.objective: {kind: regression, alignment: 3d | 2d}` (objectives.SoftArgmaxRegression / ProcrustesRegression) trains an absolute pose with an L1 loss instead of ranking:

- alignment '3d' (3D-grounded alignment kept): the matching scores m_k of a hypothesis grid
  centred at the NOISY initial pose give p = softmax_k(m_k / tau) and the soft-argmax pose
      x = sum_k p_k x_k,  y = sum_k p_k y_k,  yaw = atan2(sum_k p_k sin yaw_k, sum_k p_k cos yaw_k).
- alignment '2d' (the baseline, no hypotheses): every node i is soft-matched on each scale l,
      q_i^l = sum_u P_i^l(u) xy(u)     (P: the point-wise softmax of cross.models.matching, xy(u) the
                                        world position of satellite pixel centre u),
  a_i = the node's camera point placed at pose (0, 0, 0) (world x, y), and the pose is the
  weighted 2D Procrustes fit of a to q (weights softmax over nodes x scales of r_i):
      yaw = atan2(sum w (a' x q'), sum w (a' . q')),  t = qbar - R(yaw) abar   (a', q' centred).
- loss (both): |x - x*| + |y - y*| + yaw_weight |wrap(yaw - yaw*)|, mean or sum over the batch
  (LossConfig.reduction), plus lambda L_mono exactly as in ranking (`combine_terms`).

Everything here is differentiable: in '2d' the depth head is trained through a_i.
"""

from __future__ import annotations

import torch

from simworld.geometry import ortho_unproject, pixel_centers, wrap_rad

from cross.config import LossConfig, SearchConfig
from cross.data.batch import Batch
from cross.models.alignment import SatelliteTarget, to_world
from cross.models.hypotheses import grid_hypotheses
from cross.models.inference import SearchResult, model_score_fn
from cross.models.losses import combine_terms, hypotheses_around, prepare_for_loss
from cross.models.matching import pointwise_probs


# The Procrustes yaw is atan2 of a weighted cross-covariance (sin, cos) in m^2, whose gradient is
# (cos, -sin) / r^2 (r^2 = sin^2 + cos^2): when the soft matches sit near their centroid (a
# near-uniform point-wise softmax, as at init) r falls to 0.06 m^2 and below and one sample's yaw
# gradient reaches 1e5-1e6; float32 then overflows and training stops on a NaN (the ablation's
# baseline at step 238, docs/ablations.md). Its gradient is therefore damped by r^2 / (r^2 + d^2):
# atan2's to <= 1 % where r >= 10 d, bounded by 1 / (2 d) everywhere; the angle itself is exact.
PROCRUSTES_YAW_DAMPING_M2 = 1.0


def _angle(sin: torch.Tensor, cos: torch.Tensor, damping: float = 0.0) -> torch.Tensor:
    """atan2(sin, cos) to the last bit, with a finite gradient at an exactly zero resultant (a
    uniform softmax over a full-circle yaw grid, or coincident points: there cos is replaced by a
    tiny positive value, angle 0). damping d > 0 scales the gradient by r^2 / (r^2 + d^2)."""
    zero = (sin == 0) & (cos == 0)
    angle = torch.atan2(sin, torch.where(zero, torch.full_like(cos, 1e-12), cos))
    if damping <= 0:
        return angle
    s0, c0 = sin.detach(), cos.detach()
    # zero in value, gradient (c0, -s0) / (r0^2 + d^2): the damped gradient of atan2
    linear = (c0 * sin - s0 * cos) / (s0 * s0 + c0 * c0 + damping * damping)
    return angle.detach() + linear - linear.detach()


def soft_argmax_pose(m: torch.Tensor, poses: torch.Tensor, scale) -> torch.Tensor:
    """Scores m (B, K) of hypotheses poses (B, K, 3) -> (B, 3) expected pose under
    p = softmax(m * scale); yaw as the angle of the expected unit vector (wraps at +-pi)."""
    p = (m * scale).softmax(-1)
    x = (p * poses[..., 0]).sum(-1)
    y = (p * poses[..., 1]).sum(-1)
    yaw = _angle((p * torch.sin(poses[..., 2])).sum(-1), (p * torch.cos(poses[..., 2])).sum(-1))
    return torch.stack([x, y, yaw], -1)


def pose_l1(pred: torch.Tensor, true: torch.Tensor, yaw_weight: float,
            reduction: str = "mean") -> torch.Tensor:
    """|dx| + |dy| + yaw_weight |wrap(dyaw)| per sample (B, 3) pairs; mean or sum over B."""
    per = (pred[:, 0] - true[:, 0]).abs() + (pred[:, 1] - true[:, 1]).abs() \
        + yaw_weight * wrap_rad(pred[:, 2] - true[:, 2]).abs()
    return per.sum() if reduction == "sum" else per.mean()


def weighted_procrustes(a: torch.Tensor, b: torch.Tensor, w: torch.Tensor,
                        damping: float = PROCRUSTES_YAW_DAMPING_M2) -> torch.Tensor:
    """Closed-form (x, y, yaw) minimising sum w |R(yaw) a + t - b|^2 (the yaw's gradient damped
    by `damping`, m^2, see PROCRUSTES_YAW_DAMPING_M2; 0: atan2's own).

    a, b: (B, M, 2); w: (B, M) non-negative (normalised here). Returns (B, 3) = (t_x, t_y, yaw).
    """
    w = w / w.sum(-1, keepdim=True).clamp_min(1e-12)
    abar = (w[..., None] * a).sum(1)
    bbar = (w[..., None] * b).sum(1)
    ac, bc = a - abar[:, None], b - bbar[:, None]
    sin = (w * (ac[..., 0] * bc[..., 1] - ac[..., 1] * bc[..., 0])).sum(-1)
    cos = (w * (ac * bc).sum(-1)).sum(-1)
    yaw = _angle(sin, cos, damping)
    c, s = torch.cos(yaw), torch.sin(yaw)
    tx = bbar[:, 0] - (c * abar[:, 0] - s * abar[:, 1])
    ty = bbar[:, 1] - (s * abar[:, 0] + c * abar[:, 1])
    return torch.stack([tx, ty, yaw], -1)


def satellite_pixel_xy(target: SatelliteTarget, h: int, w: int) -> torch.Tensor:
    """World (x, y) of the pixel centres of an h x w map over the tile: (B, h w, 2), row-major.

    Map pixel (i, j) covers the full-resolution pixels around ((j + 0.5) S / w, (i + 0.5) S / h)
    (the convention `sample_maps` reads with), mapped by the tile's ortho camera.
    """
    S = target.size
    c = target.center
    uv = torch.as_tensor(pixel_centers(w, h), dtype=c.dtype, device=c.device).reshape(-1, 2)
    uv = uv * torch.tensor([S / w, S / h], dtype=c.dtype, device=c.device)
    return ortho_unproject(uv[None], c[:, None], S, target.mpp[:, None])


def soft_matches(s_g: torch.Tensor, target: SatelliteTarget, scale) -> torch.Tensor:
    """q_i^l = sum_u P_i^l(u) xy(u): s_g (B, N, E) -> (B, L, N, 2) world (x, y)."""
    out = []
    for P in pointwise_probs(s_g, target.emb, scale):
        B, N, h, w = P.shape
        xy = satellite_pixel_xy(target, h, w)                            # (B, h w, 2)
        out.append(torch.einsum("bnp,bpc->bnc", P.reshape(B, N, h * w), xy))
    return torch.stack(out, 1)


def procrustes_pose(model, prep) -> tuple[torch.Tensor, torch.Tensor]:
    """The 2D-2D baseline's pose (B, 3) and its score (B,): minus the weighted mean squared
    residual (m^2) of the Procrustes fit."""
    if not isinstance(prep.target, SatelliteTarget):
        raise NotImplementedError("alignment '2d' needs a satellite target")
    scale = model.logit_scale()
    q = soft_matches(prep.nodes.emb, prep.target, scale)                 # (B, L, N, 2)
    B, L, N, _ = q.shape
    origin = prep.points_cam.new_zeros(B, 1, 3)
    a = to_world(prep.points_cam, origin, prep.cam_z)[:, 0, :, :2]       # (B, N, 2)
    a = a[:, None].expand(B, L, N, 2).reshape(B, L * N, 2)
    q = q.reshape(B, L * N, 2)
    w = prep.nodes.rel[:, None].expand(B, L, N).reshape(B, L * N).softmax(-1)
    pose = weighted_procrustes(a, q, w)
    c, s = torch.cos(pose[:, 2:]), torch.sin(pose[:, 2:])
    fit = torch.stack([c * a[..., 0] - s * a[..., 1], s * a[..., 0] + c * a[..., 1]], -1) \
        + pose[:, None, :2]
    return pose, -(w * ((fit - q) ** 2).sum(-1)).sum(-1)


def soft_argmax_prediction(model, batch: Batch, prep, cfg: LossConfig,
                           generator: torch.Generator | None) -> torch.Tensor:
    """3D alignment kept: the soft-argmax over `cfg.hypotheses` centred at batch.pose_init (a
    grid, or the centre plus random perturbations in random mode). (B, 3)"""
    poses = hypotheses_around(batch.pose_init, cfg.hypotheses, generator)
    m, _ = model.score(prep, poses, cfg.chunk_size, cfg.checkpoint_chunks)
    return soft_argmax_pose(m, poses, model.logit_scale())


def procrustes_prediction(model, batch: Batch, prep, cfg: LossConfig,
                          generator: torch.Generator | None) -> torch.Tensor:
    """The 2D-2D baseline: the Procrustes pose of 2D soft matches. (B, 3)"""
    return procrustes_pose(model, prep)[0]


def regression_loss(model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None = None,
                    prep=None, predict=soft_argmax_prediction) -> dict[str, torch.Tensor]:
    """L1 pose regression of `predict`'s pose + lambda L_mono; keys as `losses.training_loss`
    ('rank' holds the L1 term). `per_scale_terms` does not apply (there is one pose)."""
    if cfg.supervision != "full":
        raise ValueError(f"pose regression needs loss.supervision 'full', got "
                         f"{cfg.supervision!r}")
    true = batch.pose_true
    if not torch.isfinite(true).all():
        raise ValueError("pose regression needs a finite pose_true for every sample")
    prep = prepare_for_loss(model, batch, cfg, prep)
    scale = model.logit_scale()
    pred = predict(model, batch, prep, cfg, generator)
    term = pose_l1(pred, true, cfg.regression_yaw_weight, cfg.reduction)
    return combine_terms([term], prep, batch, cfg, cfg.reduction, scale)


@torch.no_grad()
def localize_procrustes(model, prep, centre: torch.Tensor, cfg: SearchConfig) -> SearchResult:
    """The 2D-2D baseline's inference: the Procrustes pose (centre unused), one hypothesis."""
    pose, s = procrustes_pose(model, prep)
    hyps, scores = pose[:, None], s[:, None]
    return SearchResult(pose, s, hyps, scores, scores.view(-1, 1, 1, 1), [(hyps, scores)])


@torch.no_grad()
def localize_soft_argmax(model, prep, centre: torch.Tensor, cfg: SearchConfig) -> SearchResult:
    """The 3D-alignment regression's inference: the soft-argmax over the grid `cfg` names around
    `centre` - exhaustive: (n_xy, n_yaw); c2f: its coarse grid (c2f_coarse_xy, c2f_coarse_yaw)
    only, no refinement levels. The result's score is m at the regressed pose; hypotheses /
    scores / score_map are the grid's."""
    if cfg.search == "exhaustive":
        n_xy, n_yaw = cfg.n_xy, cfg.n_yaw
    else:
        n_xy, n_yaw = cfg.c2f_coarse_xy, cfg.c2f_coarse_yaw
    score_fn = model_score_fn(model, prep, cfg.chunk_size)
    hyps = grid_hypotheses(centre, n_xy, n_yaw, cfg.max_xy_m, cfg.max_yaw_rad)
    scores = score_fn(hyps)
    pose = soft_argmax_pose(scores, hyps, model.logit_scale())
    s = score_fn(pose[:, None])[:, 0]
    return SearchResult(pose, s, hyps, scores, scores.view(-1, n_xy, n_xy, n_yaw),
                        [(hyps, scores)])
