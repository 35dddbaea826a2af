"""torchrun DDP: process group set-up, gradient averaging and the 3-DoF weak loss across GPUs.

`torchrun --nproc_per_node W -m cross.cli train ...` sets RANK / WORLD_SIZE / LOCAL_RANK; the
trainer then uses NCCL on CUDA (one GPU per LOCAL_RANK) or gloo on CPU. Gradients are averaged
with one all_reduce per parameter after backward (`average_gradients`), which makes W
processes with B / W samples each equal one process with B samples for every loss whose
reduction is a batch mean (the model has no batch statistics: GroupNorm only).

3-DoF weak supervision ranks each ground image against every satellite tile of the GLOBAL
batch: `weak_3dof_loss` gathers the other processes' satellite maps with
`torch.distributed.nn.functional.all_gather` (differentiable: the backward pass returns each
process the gradient of every loss term that used its tiles), so the in-batch negatives are
the same as in one process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch.distributed.nn.functional import all_gather

from cross.config import LossConfig
from cross.data.batch import Batch, hide_unsupervised
from cross.models.alignment import SatelliteTarget
from cross.models.cross_model import Prepared
from cross.models.hypotheses import RowSlice
from cross.models.losses import (
    combine_terms, hypotheses_around, prepare_for_loss, training_loss,
)


@dataclass
class DistInfo:
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def enabled(self) -> bool:
        return self.world > 1

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_from_env(device_kind: str) -> DistInfo:
    """Join the torchrun process group if WORLD_SIZE > 1 (gloo on CPU, NCCL on CUDA)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device_kind == "cuda" else "gloo")
    return DistInfo(rank, world, local)


def average_gradients(params, world: int, op: str = "mean") -> None:
    """All-reduce every gradient (sum, divided by `world` for op='mean')."""
    if world <= 1:
        return
    for p in params:
        if p.grad is None:
            p.grad = torch.zeros_like(p)
        dist.all_reduce(p.grad, op=dist.ReduceOp.SUM)
        if op == "mean":
            p.grad.div_(world)


def reduce_scalar(x: torch.Tensor, world: int, op: str = "mean") -> torch.Tensor:
    if world <= 1:
        return x
    y = x.detach().clone()
    dist.all_reduce(y, op=dist.ReduceOp.SUM)
    return y / world if op == "mean" else y


def _gather(t: torch.Tensor, grad: bool) -> torch.Tensor:
    """(B_local, ...) on every rank -> (B_global, ...) in rank order."""
    if grad:
        return torch.cat(all_gather(t.contiguous()), 0)
    out = [torch.empty_like(t) for _ in range(dist.get_world_size())]
    dist.all_gather(out, t.contiguous())
    return torch.cat(out, 0)


def step_generator(seed: int, step: int, info: "DistInfo", local_batch: int) -> RowSlice:
    """The hypothesis generator of training step `step`: one seeded draw over the global batch,
    of which this process keeps its rows (so 1 and W processes draw the same hypotheses)."""
    g = torch.Generator().manual_seed(seed * 1000003 + step)
    return RowSlice(g, info.rank * local_batch, info.world * local_batch)


def weak_3dof_loss(model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None,
                   info: DistInfo) -> dict[str, torch.Tensor]:
    """3-DoF weak ranking over the global batch (local ground rows x all satellite tiles)."""
    if cfg.weak_mirror_negatives or cfg.weak_outside_negatives or cfg.weak_yaw_negatives:
        raise ValueError("loss.weak_mirror_negatives, weak_outside_negatives and "
                         "weak_yaw_negatives are single-process options: train them without "
                         "torchrun")
    batch = hide_unsupervised(batch, "weak_3dof")
    prep = prepare_for_loss(model, batch, cfg)
    scale = model.logit_scale()
    h, red = cfg.hypotheses, cfg.reduction
    t = prep.target
    target = SatelliteTarget([_gather(e, True) for e in t.emb], [_gather(r, True) for r in t.rel],
                             _gather(t.center, False), _gather(t.mpp, False), t.size,
                             t.outside_logit)
    init = _gather(batch.pose_init, False)                      # (Bg, 3)
    if isinstance(generator, RowSlice):   # every process scores the whole gathered batch
        generator = RowSlice(generator.generator, 0, init.shape[0])
    poses = hypotheses_around(init, h, generator)
    Bl, Bg, K = batch.pose_init.shape[0], init.shape[0], poses.shape[1]
    dev = init.device
    gi = torch.arange(Bl, device=dev).repeat_interleave(Bg)
    tj = torch.arange(Bg, device=dev).repeat(Bl)
    full = Prepared(prep.ground, prep.nodes, prep.points_cam, prep.cam_z, target)
    m, ml = model.score(full.pair(gi, tj), poses[tj], cfg.chunk_size, cfg.checkpoint_chunks)
    label = torch.arange(Bl, device=dev) + info.rank * Bl

    def term(s: torch.Tensor) -> torch.Tensor:
        pooled = s.reshape(Bl, Bg, K).max(-1).values
        return F.cross_entropy(pooled * scale, label, reduction=red)

    terms = [term(m)]
    if cfg.per_scale_terms:
        terms += [term(ml[..., l]) for l in range(ml.shape[-1])]
    return combine_terms(terms, prep, batch, cfg, red, scale)


def step_loss(model, batch: Batch, cfg: LossConfig, generator: torch.Generator | None,
              info: DistInfo) -> dict[str, torch.Tensor]:
    """The training loss of one (local) batch; 3-DoF weak gathers negatives across processes."""
    if info.enabled and cfg.supervision == "weak_3dof":
        return weak_3dof_loss(model, batch, cfg, generator, info)
    return training_loss(model, batch, cfg, generator)
