"""Experiment-time derivations from ground truth, never stored (SPEC section 3).

Everything is a pure function of (experiment seed, sample id, settings): each sample gets its
own `np.random.SeedSequence([seed, sample_key(sample_id), stream])`, like OrienterNet's
`SeedSequence([seed, idx])` but keyed by the sample id (hashed stably with sha256) instead of a
position, so the value does not depend on split order, `--limit` or the number of workers.
Streams keep the pose noise and the depth prior independent of each other.

- `initial_pose`: true pose + translation uniform in the +-T m square box and yaw uniform in
  +-O degrees. The three uniforms in [-1, 1] are drawn once per (seed, sample) and scaled, so
  the noise settings are nested: a sample's offset at T = 20 is twice its offset at T = 10.
- `mono_prior`: a stand-in for a monocular depth network (Depth Anything 3 in the paper): true
  depth under an unknown per-image scale, a mild monotone power distortion, blur across object
  boundaries and multiplicative noise, each a knob of `MonoPriorConfig`. Pixels without depth
  (0, sky) stay 0, or with `sky_depth_m` get that depth first (a network's far plane).
"""

from __future__ import annotations

import math
from typing import Optional

import cv2
import numpy as np
from pydantic import Field, model_validator

from simworld.config import StrictModel
from simworld.dataset.streams import sample_rng
from simworld.geometry import wrap_rad

ORIENTATION_NOISE_DEG = (0.0, 10.0, 45.0, 180.0)  # the settings the experiments use


class NoiseSetting(StrictModel):
    """Initial-pose noise: translation in a +-translation_m square, yaw in +-orientation_deg."""
    translation_m: float = Field(20.0, ge=0)
    orientation_deg: float = Field(0.0, ge=0, le=180)


def initial_pose(seed: int, sample_id: str, pose_true, noise: NoiseSetting) -> np.ndarray:
    """Noisy initial pose (3,) float64 (x, y, yaw radians wrapped to (-pi, pi])."""
    x, y, yaw = (float(v) for v in pose_true)
    u = sample_rng(seed, sample_id, "pose").uniform(-1.0, 1.0, size=3)
    return np.array([x + u[0] * noise.translation_m, y + u[1] * noise.translation_m,
                     float(wrap_rad(yaw + u[2] * math.radians(noise.orientation_deg)))])


class MonoPriorConfig(StrictModel):
    """Knobs of the simulated monocular depth prior (0 turns a corruption off).

    d' = s * ref * (d / ref) ** g, s log-uniform in [scale_min, scale_max] (unknown to the
    method), g uniform in [gamma_min, gamma_max] (monotone for g > 0); then pixels within
    boundary_width_px of an instance or validity edge take a Gaussian (sigma boundary_blur_px)
    average over valid pixels, mixing the two surfaces like a network's soft edges; then
    multiplicative log-normal noise of sigma noise_std per pixel.
    """
    scale_min: float = Field(0.3, gt=0)
    scale_max: float = Field(3.0, gt=0)
    gamma_min: float = Field(0.9, gt=0)
    gamma_max: float = Field(1.1, gt=0)
    ref_depth_m: float = Field(10.0, gt=0)
    boundary_width_px: int = Field(2, ge=0)
    boundary_blur_px: float = Field(1.5, ge=0)
    noise_std: float = Field(0.03, ge=0)
    # Depth given to pixels with no surface (sky) before the corruptions, like a monocular
    # network that puts the sky at its far plane; None: no prior there (0).
    sky_depth_m: Optional[float] = Field(None, gt=0)

    @model_validator(mode="after")
    def _ranges(self):
        if self.scale_min > self.scale_max:
            raise ValueError("scale_min must be <= scale_max")
        if self.gamma_min > self.gamma_max:
            raise ValueError("gamma_min must be <= gamma_max")
        return self


def mono_prior_params(seed: int, sample_id: str, cfg: MonoPriorConfig) -> tuple[float, float, np.random.Generator]:
    """(scale, gamma, generator for the noise) of one sample."""
    rng = sample_rng(seed, sample_id, "mono")
    scale = math.exp(rng.uniform(math.log(cfg.scale_min), math.log(cfg.scale_max)))
    gamma = float(rng.uniform(cfg.gamma_min, cfg.gamma_max))
    return scale, gamma, rng


def boundary_mask(instance: np.ndarray, valid: np.ndarray, width: int) -> np.ndarray:
    """(H, W) bool: pixels within `width` px of an instance-id change or a valid/invalid edge."""
    edge = np.zeros(instance.shape, bool)
    for a, b in ((instance, instance), (valid, valid)):
        dv = a[1:, :] != b[:-1, :]
        dh = a[:, 1:] != b[:, :-1]
        edge[1:, :] |= dv
        edge[:-1, :] |= dv
        edge[:, 1:] |= dh
        edge[:, :-1] |= dh
    if width > 1:
        k = np.ones((2 * width - 1, 2 * width - 1), np.uint8)
        edge = cv2.dilate(edge.astype(np.uint8), k) > 0
    return edge


def mono_prior(depth: np.ndarray, instance: np.ndarray, seed: int, sample_id: str,
               cfg: MonoPriorConfig) -> np.ndarray:
    """Simulated monocular depth (H, W) float32 from true depth (H, W) and instances (H, W)."""

    depth = np.asarray(depth, np.float32)
    if cfg.sky_depth_m is not None:
        depth = np.where(depth > 0, depth, np.float32(cfg.sky_depth_m))
    valid = depth > 0
    scale, gamma, rng = mono_prior_params(seed, sample_id, cfg)
    ref = np.float32(cfg.ref_depth_m)
    # float32 throughout: this runs per item in the DataLoader
    d = np.where(valid, np.float32(scale) * ref * np.power(np.where(valid, depth, ref) / ref,
                                                          np.float32(gamma)), np.float32(0))
    if cfg.boundary_width_px > 0 and cfg.boundary_blur_px > 0:
        edge = boundary_mask(np.asarray(instance), valid, cfg.boundary_width_px) & valid
        if edge.any():
            num = cv2.GaussianBlur(d, (0, 0), cfg.boundary_blur_px)
            den = cv2.GaussianBlur(valid.astype(np.float32), (0, 0), cfg.boundary_blur_px)
            d = np.where(edge, num / np.maximum(den, np.float32(1e-6)), d)
    if cfg.noise_std > 0:
        d = d * np.exp(rng.standard_normal(d.shape, dtype=np.float32) * np.float32(cfg.noise_std))
    return np.where(valid, d, 0.0).astype(np.float32)
