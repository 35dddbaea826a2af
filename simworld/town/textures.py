"""Procedural textures (uint8 RGB images) for facades and ground surfaces.

Texcoord convention (OpenGL / USD `st`): u to the right across the image, v = 0 at the
image's bottom row (pixel row = (1 - v) * H); textures repeat (wrap) outside [0, 1].
A facade texture is one bay (BAY_M wide) by one floor: a wall with one window and, in its
bottom eighth (v < 1/8), a slab band in the roof colour; roofs point their texcoords at
ROOF_UV, inside that band, so one texture per building carries walls, windows and roof.
The recipes' numbers (window sizes, shades, noise amplitudes) are data: assets/textures.yaml.
"""

from __future__ import annotations

import numpy as np

from simworld.assets import FacadeRecipe, shipped

BAY_M = 3.0
ROOF_UV = (0.5, 0.0625)
TEX = 64
RECIPES = shipped().textures


def _rgb8(c) -> np.ndarray:
    return np.clip(np.round(np.asarray(c) * 255.0), 0, 255).astype(np.uint8)


def facade_texture(wall, roof, window, rng: np.random.Generator, tall: bool,
                   recipe: FacadeRecipe = RECIPES.facade) -> np.ndarray:
    """(64, 64, 3) one bay by one floor; `tall` windows (houses) or wide ones (offices)."""
    img = np.empty((TEX, TEX, 3), np.uint8)
    noise = rng.normal(0.0, recipe.wall_noise, (TEX, TEX, 1))
    img[:] = _rgb8(np.clip(np.asarray(wall) + noise, 0, 1))
    band = TEX // 8
    img[TEX - band:] = _rgb8(roof)
    r0, r1, c0, c1 = recipe.tall_window_px if tall else recipe.wide_window_px
    fr = recipe.frame_px
    img[r0 - fr:r1 + fr, c0 - fr:c1 + fr] = _rgb8(np.asarray(wall) * recipe.frame_shade)   # frame
    win = np.asarray(window)
    grad = np.linspace(*recipe.glass_gradient, r1 - r0)[:, None, None]
    img[r0:r1, c0:c1] = _rgb8(np.clip(win * grad, 0, 1))
    img[r0:r1, (c0 + c1) // 2] = _rgb8(np.asarray(wall) * recipe.mullion_shade)          # mullion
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
    img = noise_texture(base, rng, RECIPES.paving_noise, size)
    joint = _rgb8(np.asarray(base) * RECIPES.paving_joint_shade)
    for k in (0, size // 2):
        img[k:k + 2] = joint
        img[:, k:k + 2] = joint
    return img
