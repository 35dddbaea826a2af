"""Procedural textures (uint8 RGB images) for facades and ground surfaces.

Texcoord convention (OpenGL / USD `st`): u to the right across the image, v = 0 at the
image's bottom row (pixel row = (1 - v) * H); textures repeat (wrap) outside [0, 1].
A facade texture is one bay (BAY_M wide) by one floor: a wall with one window and, in its
bottom eighth (v < 1/8), a slab band in the roof colour; roofs point their texcoords at
ROOF_UV, inside that band, so one texture per building carries walls, windows and roof.
"""

from __future__ import annotations

import numpy as np

BAY_M = 3.0
ROOF_UV = (0.5, 0.0625)
TEX = 64


def _rgb8(c) -> np.ndarray:
    return np.clip(np.round(np.asarray(c) * 255.0), 0, 255).astype(np.uint8)


def facade_texture(wall, roof, window, rng: np.random.Generator, tall: bool) -> np.ndarray:
    """(64, 64, 3) one bay by one floor; `tall` windows (houses) or wide ones (offices)."""
    img = np.empty((TEX, TEX, 3), np.uint8)
    noise = rng.normal(0.0, 0.025, (TEX, TEX, 1))
    img[:] = _rgb8(np.clip(np.asarray(wall) + noise, 0, 1))
    band = TEX // 8
    img[TEX - band:] = _rgb8(roof)
    if tall:
        r0, r1, c0, c1 = 14, 46, 22, 42
    else:
        r0, r1, c0, c1 = 12, 44, 6, 58
    img[r0 - 2:r1 + 2, c0 - 2:c1 + 2] = _rgb8(np.asarray(wall) * 0.7)   # frame
    win = np.asarray(window)
    grad = np.linspace(1.15, 0.85, r1 - r0)[:, None, None]
    img[r0:r1, c0:c1] = _rgb8(np.clip(win * grad, 0, 1))
    img[r0:r1, (c0 + c1) // 2] = _rgb8(np.asarray(wall) * 0.8)          # mullion
    return img


def noise_texture(base, rng: np.random.Generator, amp: float, size: int = TEX) -> np.ndarray:
    """Tileable low-contrast noise around `base` (asphalt, paving, grass)."""
    k = rng.normal(0.0, 1.0, (size // 8, size // 8))
    # periodic upsampling keeps the tile seamless
    up = np.kron(k, np.ones((8, 8)))
    up = 0.5 * up + 0.5 * np.roll(np.roll(up, 4, 0), 4, 1)
    fine = rng.normal(0.0, 0.5, (size, size))
    n = (up + fine)[..., None] * amp
    return _rgb8(np.clip(np.asarray(base) * (1 + n), 0, 1))


def paving_texture(base, rng: np.random.Generator, size: int = TEX) -> np.ndarray:
    """Square paving slabs with darker joints (one tile = 2 slabs each way)."""
    img = noise_texture(base, rng, 0.05, size)
    joint = _rgb8(np.asarray(base) * 0.75)
    for k in (0, size // 2):
        img[k:k + 2] = joint
        img[:, k:k + 2] = joint
    return img
