"""Structure-aware matching (paper Sec. 3.4) and chunked scoring of pose hypotheses.

For node i and scale l (eqs. 12-14):
    c_i^l = cos(s_i, s_i^l)
    w_i^l = exp(r_i + r_i^l) / sum_{i', l'} exp(r_i' + r_i'^l')     (softmax over N x L)
    m     = sum_{i, l} w_i^l c_i^l
The per-scale variant (authors' code, `per_scale_terms`) softmaxes over the N nodes of one
scale: m^l = sum_i softmax_i(r_i + r_i^l) c_i^l.

Exclusive point-wise matching (`model.matching: {kind: pointwise}`, the ablation of
docs/ablations.md) replaces c_i^l by a log-probability over the whole satellite map:
    P_i^l(u) = softmax_u(cos(s_i, f^l(u)) / tau)        (all pixels u of scale l's map)
    m        = sum_{i, l} w_i^l log P_i^l(p_i^l(H))     (P sampled bilinearly, then the log)
with the same weights w_i^l, so a node that matches a similar-looking but different place
takes probability mass away from its true place and is penalised.
"""

from __future__ import annotations

import torch
from torch.utils.checkpoint import checkpoint

from cross.models.alignment import (SatelliteTarget, sample_maps, sample_target,
                                    target_reliability, to_world)
from cross.models.nodes import Nodes

POINTWISE_EPS = 1e-8   # floor of a sampled probability before the log (outside the tile too)


def cosine(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-8, dim: int = -1) -> torch.Tensor:
    """Cosine similarity over `dim` (the last by default); 0 where either vector is zero.

    a . b / max(|a| |b|, eps), written with squared norms: torch's norm reduces over a
    non-last dim (the channels-first scoring) ~50x slower than a sum of squares, and the
    clamp before the root keeps zero vectors' gradients at 0 rather than NaN."""
    sq = (a.square().sum(dim) * b.square().sum(dim)).clamp_min(eps * eps)
    return (a * b).sum(dim) * torch.rsqrt(sq)


def node_weights(r_g: torch.Tensor, r_t: torch.Tensor) -> torch.Tensor:
    """w_i^l: r_g (B, N), r_t (B, K, L, N) -> (B, K, L, N), summing to 1 over (L, N)."""
    logits = r_g[:, None, None, :] + r_t
    B, K, L, N = logits.shape
    return logits.reshape(B, K, L * N).softmax(-1).view(B, K, L, N)


def target_cosines(target, world: torch.Tensor, s_g: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """c_i^l = cos(s_i, s_i^l) and r_i^l of nodes projected into a target: the values
    `structure_score(s_g, r_g, *align(target, world))` scores, computed scale by scale on the
    channels-first samples, so no (B, K, L, N, E) copy is made (the hot loop of training).

    world: (B, K, N, 3); s_g: (B, N, E). Returns c (B, K, L, N) (0 where the target does not
    see the node, as for align's zeroed samples) and r_t (B, K, L, N).
    """
    embs, rel, inside = sample_target(target, world)
    g = s_g.transpose(1, 2)[:, :, None, :]                              # (B, E, 1, N)
    c = torch.stack([cosine(g, e, dim=1) for e in embs], 2)             # (B, K, L, N)
    c = c * inside[:, :, None, :].to(c.dtype)
    return c, target_reliability(rel, inside, target.outside_logit)


def structure_score(s_g: torch.Tensor, r_g: torch.Tensor, s_t: torch.Tensor,
                    r_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Scores of hypotheses from the sampled target features.

    s_g: (B, N, E) node embeddings; r_g: (B, N) node reliability logits;
    s_t: (B, K, L, N, E) target embeddings; r_t: (B, K, L, N) target reliability logits.
    Returns m (B, K) (weights over all nodes x scales) and per-scale m^l (B, K, L).
    """
    c = cosine(s_g[:, None, None], s_t)                                   # (B, K, L, N)
    return weighted_score(c, r_g, r_t)


def weighted_score(values: torch.Tensor, r_g: torch.Tensor,
                   r_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """sum_{i,l} w_i^l v_i^l (B, K) and per scale sum_i softmax_i(r_i + r_i^l) v_i^l (B, K, L).

    values, r_t: (B, K, L, N); r_g: (B, N).
    """
    m = (node_weights(r_g, r_t) * values).sum((-1, -2))
    w_l = (r_g[:, None, None, :] + r_t).softmax(-1)
    return m, (w_l * values).sum(-1)


def pointwise_probs(s_g: torch.Tensor, maps: list[torch.Tensor],
                    scale: torch.Tensor | float) -> list[torch.Tensor]:
    """P_i^l(u) = softmax over all pixels u of map l of cos(s_i, f^l(u)) * scale.

    s_g: (B, N, E) node embeddings; maps[l]: (B, E, h_l, w_l) satellite embeddings;
    scale: 1 / tau. Returns [(B, N, h_l, w_l)], each summing to 1 over its pixels.
    """
    out = []
    g = s_g / s_g.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    for f in maps:
        B, E, h, w = f.shape
        fn = f / f.norm(dim=1, keepdim=True).clamp_min(1e-8)
        c = torch.einsum("bne,bep->bnp", g, fn.flatten(2))           # (B, N, h w)
        out.append((c * scale).softmax(-1).view(B, -1, h, w))
    return out


def sample_pointwise(target: SatelliteTarget, world: torch.Tensor,
                     probs: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """log P_i^l at each node's own projection, and the target reliability there.

    world: (B, K, N, 3) projected nodes; probs: `pointwise_probs` [(B, N, h_l, w_l)].
    Returns log P (B, K, L, N) (log of the bilinear sample, floored at POINTWISE_EPS; nodes
    outside the tile read the floor) and r_t (B, K, L, N) (zero outside, as in `align`).
    """
    B, K, N, _ = world.shape
    uv, inside = target.project(world)
    S = target.size
    rel = sample_maps(target.rel, uv.reshape(B, K * N, 2), S, S)
    r_t = torch.stack([r[..., 0].view(B, K, N) for r in rel], 2)
    # node i samples only its own map: fold the nodes into the batch of grid_sample
    uv_n = uv.transpose(1, 2).reshape(B * N, K, 2)
    p = []
    for P in probs:
        s = sample_maps([P.reshape(B * N, 1, *P.shape[-2:])], uv_n, S, S)[0]   # (B N, K, 1)
        p.append(s[..., 0].view(B, N, K).transpose(1, 2))
    mask = inside[:, :, None, :]
    p = torch.stack(p, 2)
    logp = torch.where(mask, p, torch.zeros_like(p)).clamp_min(POINTWISE_EPS).log()
    return logp, r_t * mask.to(r_t.dtype)


def _score_chunk(points_cam, emb, rel, cam_z, poses, target):
    c, r_t = target_cosines(target, to_world(points_cam, poses, cam_z), emb)
    return weighted_score(c, rel, r_t)


def _pointwise_chunk(points_cam, rel, cam_z, poses, target, *probs):
    logp, r_t = sample_pointwise(target, to_world(points_cam, poses, cam_z), list(probs))
    return weighted_score(logp, rel, r_t)


def score_hypotheses_pointwise(nodes: Nodes, points_cam: torch.Tensor, cam_z: torch.Tensor,
                               target, poses: torch.Tensor, scale: torch.Tensor | float,
                               chunk_size: int = 2048, use_checkpoint: bool = False
                               ) -> tuple[torch.Tensor, torch.Tensor]:
    """`score_hypotheses` with exclusive point-wise matching (m = sum w log P, see above).

    scale: 1 / tau of the point-wise softmax. Only a SatelliteTarget has the full maps the
    softmax runs over. The maps P (B, N, L, h, w floats) are computed once for all chunks.
    """
    if not isinstance(target, SatelliteTarget):
        raise NotImplementedError("matching 'pointwise' is implemented for satellite targets "
                                  f"only, got a {type(target).__name__}")
    probs = pointwise_probs(nodes.emb, target.emb, scale)
    ms, mls = [], []
    for k0 in range(0, poses.shape[1], chunk_size):
        args = (points_cam, nodes.rel, cam_z, poses[:, k0: k0 + chunk_size])
        if use_checkpoint and torch.is_grad_enabled():
            m, ml = checkpoint(lambda *a: _pointwise_chunk(*a[:4], target, *a[4:]), *args,
                               *probs, use_reentrant=False)
        else:
            m, ml = _pointwise_chunk(*args, target, *probs)
        ms.append(m)
        mls.append(ml)
    return torch.cat(ms, 1), torch.cat(mls, 1)


def score_hypotheses(nodes: Nodes, points_cam: torch.Tensor, cam_z: torch.Tensor, target,
                     poses: torch.Tensor, chunk_size: int = 2048,
                     use_checkpoint: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """Score every hypothesis of every sample, `chunk_size` hypotheses at a time.

    nodes: the ground graphs (B, N); points_cam: (B, N, 3) their back-projected camera points;
    cam_z: (B,) camera world z; target: SatelliteTarget or GroundTarget (batch B);
    poses: (B, K, 3) hypotheses (x, y, yaw). Returns m (B, K) and m^l (B, K, L).
    Memory per chunk ~ B * chunk * N * L * (E + 1) floats. With use_checkpoint (and grad on)
    a chunk's activations are recomputed in backward instead of stored.
    """
    ms, mls = [], []
    for k0 in range(0, poses.shape[1], chunk_size):
        chunk = poses[:, k0: k0 + chunk_size]
        args = (points_cam, nodes.emb, nodes.rel, cam_z, chunk)
        if use_checkpoint and torch.is_grad_enabled():
            m, ml = checkpoint(lambda *a: _score_chunk(*a, target), *args, use_reentrant=False)
        else:
            m, ml = _score_chunk(*args, target)
        ms.append(m)
        mls.append(ml)
    return torch.cat(ms, 1), torch.cat(mls, 1)
