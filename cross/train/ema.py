"""An exponential moving average of the trained weights (`optim.ema_decay`).

The averaged copy is what validation scores and what best.pt / latest.pt carry as 'model', so
evaluation, analyses and experiments read it unchanged; the weights the optimizer moves are
saved beside it as 'train_model', which `--resume` continues from. Averaging the late weights
of one run is the flat-minimum lever of domain generalization (SWAD, Cha et al. 2021): here the
validation median swings by metres between neighbouring checkpoints of the same run, and the
cross-area town pays for where the last step happened to land.

The decay of update t (0-based) is min(ema_decay, (1 + t) / (10 + t)), so the first hundred
steps are not pinned to the random initialisation. Non-float tensors are copied, frozen
parameters left as they are.
"""

from __future__ import annotations

import copy

import torch


def warm_decay(decay: float, t: int) -> float:
    """The decay of update t: the configured one once (1 + t) / (10 + t) exceeds it."""
    return min(decay, (1.0 + t) / (10.0 + t))


class WeightAverage:
    """`average` is a frozen copy of `model` whose float tensors follow the EMA of its own."""

    def __init__(self, model: torch.nn.Module, decay: float):
        self.decay = decay
        self.average = copy.deepcopy(model)
        self.average.eval()
        # frozen weights (a DINOv2 backbone) never change: skipping them keeps them exact and
        # keeps a pass over the backbone out of every step
        self._frozen = {n for n, p in model.named_parameters() if not p.requires_grad}

    @torch.no_grad()
    def update(self, model: torch.nn.Module, t: int) -> None:
        """Fold in `model`'s weights after optimizer update t (0-based)."""
        d = warm_decay(self.decay, t)
        src = model.state_dict()
        for name, avg in self.average.state_dict().items():
            if name in self._frozen:
                continue
            cur = src[name]
            if avg.is_floating_point():
                avg.mul_(d).add_(cur.detach(), alpha=1.0 - d)
            else:
                avg.copy_(cur)
