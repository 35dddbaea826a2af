"""Structure-aware matching (paper Sec. 3.4) and chunked scoring of pose hypotheses.

For node i and scale l (eqs. 12-14):
    c_i^l = cos(s_i, s_i^l)
    w_i^l = exp(r_i + r_i^l) / sum_{i', l'} exp(r_i' + r_i'^l')     (softmax over N x L)
    m     = sum_{i, l} w_i^l c_i^l
The per-scale variant (authors' code, `per_scale_terms`) softmaxes over the N nodes of one
scale: m^l = sum_i softmax_i(r_i + r_i^l) c_i^l.
"""

from __future__ import annotations

import torch
from torch.utils.checkpoint import checkpoint

from .alignment import align, to_world
from .nodes import Nodes


def cosine(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Cosine similarity over the last dim; 0 where either vector is zero."""
    return (a * b).sum(-1) / (a.norm(dim=-1) * b.norm(dim=-1)).clamp_min(eps)


def node_weights(r_g: torch.Tensor, r_t: torch.Tensor) -> torch.Tensor:
    """w_i^l: r_g (B, N), r_t (B, K, L, N) -> (B, K, L, N), summing to 1 over (L, N)."""
    logits = r_g[:, None, None, :] + r_t
    B, K, L, N = logits.shape
    return logits.reshape(B, K, L * N).softmax(-1).view(B, K, L, N)


def structure_score(s_g: torch.Tensor, r_g: torch.Tensor, s_t: torch.Tensor,
                    r_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Scores of hypotheses from the sampled target features.

    s_g: (B, N, E) node embeddings; r_g: (B, N) node reliability logits;
    s_t: (B, K, L, N, E) target embeddings; r_t: (B, K, L, N) target reliability logits.
    Returns m (B, K) (weights over all nodes x scales) and per-scale m^l (B, K, L).
    """
    c = cosine(s_g[:, None, None], s_t)                                   # (B, K, L, N)
    m = (node_weights(r_g, r_t) * c).sum((-1, -2))
    w_l = (r_g[:, None, None, :] + r_t).softmax(-1)
    return m, (w_l * c).sum(-1)


def _score_chunk(points_cam, emb, rel, cam_z, poses, target):
    s_t, r_t = align(target, to_world(points_cam, poses, cam_z))
    return structure_score(emb, rel, s_t, r_t)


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
