"""One DPT-style decoder (Ranftl et al. 2021) shared by the ground and satellite views.

Input: the encoder pyramid [f2, f4, f8, f16] (see `encoders.py`) and the image itself.
Output: [F1, F2, F4, F8], F_l of shape (B, C, H / l, W / l) exactly, for H, W multiples of 8.

Fusion runs coarse to fine as in DPT: each level adds a residual-conv-refined skip to the
coarser path upsampled (bilinear, align_corners=False) to the skip's exact size, then refines.
The stride-1 level fuses a light convolution of the image itself (DPT has no stride-1 input;
without it F1 would only be an upsampled F2).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

OUT_STRIDES = (1, 2, 4, 8)


class ResidualConvUnit(nn.Module):
    def __init__(self, c: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c, c, 3, 1, 1)
        self.conv2 = nn.Conv2d(c, c, 3, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv2(F.relu(self.conv1(F.relu(x))))


class FusionBlock(nn.Module):
    """out = RCU2(RCU1(skip) + up(coarse)); `coarse` None at the coarsest level."""

    def __init__(self, c: int):
        super().__init__()
        self.rcu1 = ResidualConvUnit(c)
        self.rcu2 = ResidualConvUnit(c)
        self.out = nn.Conv2d(c, c, 1)

    def forward(self, skip: torch.Tensor, coarse: torch.Tensor | None = None) -> torch.Tensor:
        x = self.rcu1(skip)
        if coarse is not None:
            x = x + F.interpolate(coarse, size=skip.shape[-2:], mode="bilinear",
                                  align_corners=False)
        return self.out(self.rcu2(x))


class DPTDecoder(nn.Module):
    def __init__(self, in_channels: list[int], c: int = 64):
        super().__init__()
        self.proj = nn.ModuleList(nn.Conv2d(ci, c, 3, 1, 1, bias=False) for ci in in_channels)
        self.stem = nn.Sequential(nn.Conv2d(3, c // 2, 3, 1, 1), nn.ReLU(inplace=True),
                                  nn.Conv2d(c // 2, c, 3, 1, 1))
        self.fuse = nn.ModuleList(FusionBlock(c) for _ in range(5))  # strides 16, 8, 4, 2, 1
        self.heads = nn.ModuleList(nn.Sequential(nn.Conv2d(c, c, 3, 1, 1), nn.ReLU(inplace=True),
                                                 nn.Conv2d(c, c, 1)) for _ in OUT_STRIDES)

    def forward(self, pyramid: list[torch.Tensor], image: torch.Tensor) -> list[torch.Tensor]:
        H, W = image.shape[-2:]
        if H % 8 or W % 8:
            raise ValueError(f"image size {H}x{W} must be a multiple of 8")
        p2, p4, p8, p16 = (proj(f) for proj, f in zip(self.proj, pyramid))
        f16 = self.fuse[0](p16)
        f8 = self.fuse[1](p8[..., : H // 8, : W // 8], f16)
        f4 = self.fuse[2](p4[..., : H // 4, : W // 4], f8)
        f2 = self.fuse[3](p2[..., : H // 2, : W // 2], f4)
        f1 = self.fuse[4](self.stem(image), f2)
        return [head(f) for head, f in zip(self.heads, (f1, f2, f4, f8))]
