"""The DINOv2 ViT (Oquab et al. 2024), written in-repo, loadable from a local checkpoint.

Parameter names follow facebookresearch/dinov2 (`DinoVisionTransformer` with block_chunks=0,
no register tokens), so the official `dinov2_vit{s,b,l}14_pretrain.pth` state dicts load with
`strict=True`:

    cls_token (1, 1, D), pos_embed (1, 1 + 37*37, D), mask_token (1, D),
    patch_embed.proj.{weight (D, 3, 14, 14), bias},
    blocks.{i}.norm1.{weight, bias}, blocks.{i}.attn.qkv.{weight, bias},
    blocks.{i}.attn.proj.{weight, bias}, blocks.{i}.ls1.gamma,
    blocks.{i}.norm2.{weight, bias}, blocks.{i}.mlp.fc1.{weight, bias},
    blocks.{i}.mlp.fc2.{weight, bias}, blocks.{i}.ls2.gamma, norm.{weight, bias}

Nothing here downloads; `load_dinov2` reads a file the user names.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import torch
import torch.nn.functional as F
from torch import nn

ARCHS = {  # name: (embed_dim, depth, num_heads)
    "dinov2_vits14": (384, 12, 6),
    "dinov2_vitb14": (768, 12, 12),
    "dinov2_vitl14": (1024, 24, 16),
}


class PatchEmbed(nn.Module):
    """(B, 3, H, W) -> (B, H/14 * W/14, D) tokens, row-major over the patch grid."""

    def __init__(self, patch_size: int, embed_dim: int):
        super().__init__()
        self.patch_size = patch_size
        self.proj = nn.Conv2d(3, embed_dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)


class LayerScale(nn.Module):
    def __init__(self, dim: int, init_values: float = 1e-5):
        super().__init__()
        self.gamma = nn.Parameter(init_values * torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class Attention(nn.Module):
    def __init__(self, dim: int, num_heads: int):
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, N, C = x.shape
        qkv = self.qkv(x).reshape(B, N, 3, self.num_heads, C // self.num_heads)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)        # (B, heads, N, C / heads)
        x = F.scaled_dot_product_attention(q, k, v)
        return self.proj(x.transpose(1, 2).reshape(B, N, C))


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Block(nn.Module):
    """Pre-norm transformer block with LayerScale on both residual branches."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, num_heads)
        self.ls1 = LayerScale(dim)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))
        self.ls2 = LayerScale(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class DinoVisionTransformer(nn.Module):
    """DINOv2 ViT with patch size 14, a class token and interpolated positional embeddings."""

    def __init__(self, embed_dim: int = 384, depth: int = 12, num_heads: int = 6,
                 patch_size: int = 14, img_size: int = 518, mlp_ratio: float = 4.0,
                 interpolate_offset: float = 0.1):
        super().__init__()
        self.embed_dim, self.patch_size = embed_dim, patch_size
        self.interpolate_offset = interpolate_offset
        self.patch_embed = PatchEmbed(patch_size, embed_dim)
        num_patches = (img_size // patch_size) ** 2
        self.cls_token = nn.Parameter(torch.zeros(1, 1, embed_dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, num_patches + 1, embed_dim))
        self.mask_token = nn.Parameter(torch.zeros(1, embed_dim))  # unused; kept for the keys
        self.blocks = nn.ModuleList(Block(embed_dim, num_heads, mlp_ratio) for _ in range(depth))
        self.norm = nn.LayerNorm(embed_dim, eps=1e-6)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.normal_(self.cls_token, std=1e-6)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.trunc_normal_(m.weight, std=0.02)
                nn.init.zeros_(m.bias)

    def interpolate_pos_encoding(self, h0: int, w0: int, dtype: torch.dtype) -> torch.Tensor:
        """Positional embedding (1, 1 + h0 w0, D) for an h0 x w0 patch grid (bicubic, as DINOv2)."""
        N = self.pos_embed.shape[1] - 1
        M = int(math.sqrt(N))
        if h0 == M and w0 == M:
            return self.pos_embed.to(dtype)
        pos = self.pos_embed.float()
        patch = pos[:, 1:].reshape(1, M, M, -1).permute(0, 3, 1, 2)
        off = self.interpolate_offset
        patch = F.interpolate(patch, scale_factor=((h0 + off) / M, (w0 + off) / M),
                              mode="bicubic", align_corners=False)
        assert patch.shape[-2:] == (h0, w0), patch.shape
        patch = patch.permute(0, 2, 3, 1).reshape(1, h0 * w0, -1)
        return torch.cat([pos[:, :1], patch], dim=1).to(dtype)

    def prepare_tokens(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) with H, W multiples of 14 -> (B, 1 + HW/196, D)."""
        B, _, H, W = x.shape
        if H % self.patch_size or W % self.patch_size:
            raise ValueError(f"ViT input {H}x{W} is not a multiple of {self.patch_size}")
        tokens = self.patch_embed(x)
        tokens = torch.cat([self.cls_token.expand(B, -1, -1).to(tokens.dtype), tokens], dim=1)
        return tokens + self.interpolate_pos_encoding(H // self.patch_size, W // self.patch_size,
                                                      tokens.dtype)

    def get_intermediate_layers(self, x: torch.Tensor, n: int | Sequence[int] = 1,
                                reshape: bool = False, return_class_token: bool = False,
                                norm: bool = True):
        """Outputs of the last `n` blocks (int) or of the blocks with indices `n` (sequence),
        as in DINOv2: tokens (B, HW, D) or, with reshape, maps (B, D, H/14, W/14)."""
        total = len(self.blocks)
        take = range(total - n, total) if isinstance(n, int) else list(n)
        outputs, tokens = [], self.prepare_tokens(x)
        for i, blk in enumerate(self.blocks):
            tokens = blk(tokens)
            if i in take:
                outputs.append(tokens)
        assert len(outputs) == len(take), f"only {len(outputs)} / {len(take)} blocks found"
        if norm:
            outputs = [self.norm(o) for o in outputs]
        cls = [o[:, 0] for o in outputs]
        outputs = [o[:, 1:] for o in outputs]
        if reshape:
            B, _, H, W = x.shape
            p = self.patch_size
            outputs = [o.reshape(B, H // p, W // p, -1).permute(0, 3, 1, 2).contiguous()
                       for o in outputs]
        if return_class_token:
            return tuple(zip(outputs, cls))
        return tuple(outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Class token after the final norm (B, D)."""
        tokens = self.prepare_tokens(x)
        for blk in self.blocks:
            tokens = blk(tokens)
        return self.norm(tokens)[:, 0]


def build_dinov2(arch: str) -> DinoVisionTransformer:
    if arch not in ARCHS:
        raise ValueError(f"unknown DINOv2 architecture {arch!r}; expected one of {list(ARCHS)}")
    dim, depth, heads = ARCHS[arch]
    return DinoVisionTransformer(embed_dim=dim, depth=depth, num_heads=heads)


def load_dinov2(arch: str, weights: str | Path) -> DinoVisionTransformer:
    """Build `arch` and load a local state dict (official key names, strict)."""
    path = Path(weights)
    if not path.is_file():
        raise FileNotFoundError(f"DINOv2 weights file {path} does not exist (nothing is "
                                "downloaded; give the path of e.g. dinov2_vits14_pretrain.pth)")
    state = torch.load(path, map_location="cpu", weights_only=True)
    for wrapper in ("model", "state_dict", "teacher"):
        if isinstance(state, dict) and wrapper in state and isinstance(state[wrapper], dict):
            state = state[wrapper]
    model = build_dinov2(arch)
    if state.get("pos_embed") is not None and state["pos_embed"].shape != model.pos_embed.shape:
        model.pos_embed = nn.Parameter(torch.zeros_like(state["pos_embed"]))
    missing, unexpected = model.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise ValueError(f"{path} does not match {arch}: missing keys {missing[:5]}, "
                         f"unexpected keys {unexpected[:5]}")
    return model
