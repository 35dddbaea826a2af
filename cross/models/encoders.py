"""Pluggable image encoders. Every encoder maps an image in [0, 1] to a 4-level pyramid.

Contract: `forward(image (B, 3, H, W)) -> [f2, f4, f8, f16]` with `f_s` of shape
(B, out_channels[k], ceil(H / s), ceil(W / s)) at TRUE stride s of the input (pixel (i, j) of
f_s covers image pixels [s i, s i + s) x [s j, s j + s)). The shared DPT decoder
(`dpt.py`) turns that pyramid into C-channel maps at strides 1, 2, 4, 8.

- `CnnEncoder`: a small conv net trained from scratch (fast on CPU; the default).
- `DinoV2Encoder`: a frozen DINOv2 ViT (`dinov2.py`) loaded from a local weights file. The
  image is resized to the nearest multiple of 14 (the patch grid then covers exactly the same
  field as the input), four intermediate layers are read, projected to few channels and
  resampled (bilinear, align_corners=False, i.e. in the SPEC pixel convention) to the true
  strides 2, 4, 8, 16 of the input. This is where the authors' code goes wrong (its
  "scale_8" is the patch stride 1/14).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from .dinov2 import ARCHS, build_dinov2, load_dinov2

STRIDES = (2, 4, 8, 16)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def pyramid_sizes(H: int, W: int) -> list[tuple[int, int]]:
    return [(-(-H // s), -(-W // s)) for s in STRIDES]


def conv_block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    groups = 8 if cout % 8 == 0 else 1
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False),
                         nn.GroupNorm(groups, cout), nn.ReLU(inplace=True))


class CnnEncoder(nn.Module):
    """Four stages, each a stride-2 conv then a stride-1 conv; widths w, 2w, 4w, 4w."""

    def __init__(self, width: int = 32):
        super().__init__()
        widths = [width, 2 * width, 4 * width, 4 * width]
        self.out_channels = widths
        cins = [3] + widths[:-1]
        self.stages = nn.ModuleList(
            nn.Sequential(conv_block(ci, co, 2), conv_block(co, co)) for ci, co in zip(cins, widths))
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        x = (image - self.mean) / self.std
        out = []
        for stage in self.stages:
            x = stage(x)
            out.append(x)
        return out


class DinoV2Encoder(nn.Module):
    """Frozen DINOv2 + trainable DPT "reassemble" layers producing the stride-2..16 pyramid."""

    def __init__(self, arch: str, weights: str | None, layers=None, feat_dim: int = 64,
                 fp16: bool = True):
        super().__init__()
        self.fp16 = fp16
        self.vit = load_dinov2(arch, weights) if weights else build_dinov2(arch)
        for p in self.vit.parameters():
            p.requires_grad_(False)
        self.vit.eval()
        depth = len(self.vit.blocks)
        if layers is None:
            layers = [round(depth * k / 4) - 1 for k in (1, 2, 3, 4)]
            if depth == 24:
                layers = [4, 11, 17, 23]
        self.layers = list(layers)
        D = ARCHS[arch][0]
        self.out_channels = [feat_dim, 2 * feat_dim, 4 * feat_dim, 4 * feat_dim]
        self.proj = nn.ModuleList(nn.Conv2d(D, c, 1) for c in self.out_channels)
        self.refine = nn.ModuleList(conv_block(c, c) for c in self.out_channels)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def train(self, mode: bool = True):
        super().train(mode)
        self.vit.eval()  # frozen: always in inference mode
        return self

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        B, _, H, W = image.shape
        p = self.vit.patch_size
        Hp, Wp = max(p, round(H / p) * p), max(p, round(W / p) * p)
        x = (image - self.mean) / self.std
        if (Hp, Wp) != (H, W):
            x = F.interpolate(x, size=(Hp, Wp), mode="bilinear", align_corners=False,
                              antialias=True)
        with torch.no_grad(), torch.autocast("cuda", torch.float16, enabled=self.fp16 and x.is_cuda):
            feats = self.vit.get_intermediate_layers(x, n=self.layers, reshape=True)
        out = []
        for f, proj, refine, size in zip(feats, self.proj, self.refine, pyramid_sizes(H, W)):
            f = F.interpolate(proj(f.float()), size=size, mode="bilinear", align_corners=False)
            out.append(refine(f))
        return out


def build_encoder(cfg: ModelConfig) -> nn.Module:
    if cfg.backbone == "cnn":
        return CnnEncoder(cfg.cnn_width)
    return DinoV2Encoder(cfg.backbone, cfg.weights, cfg.vit_layers, cfg.feat_dim, cfg.vit_fp16)
