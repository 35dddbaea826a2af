"""Reliable structure (paper Sec. "Reliable Structure", SPEC section 5): metric depth vs truth.

The structure head's stride-1 depth (`features.model_source`) is in the convention that
`cross.models.alignment.backproject` reads: z-depth for pinhole cameras, range for equirect panoramas
- the same as the dataset's `ground_depth`, so prediction and truth are compared as they are.

Rows:
- "model": the predicted metric depth as it is (the paper's metric-scale evaluation).
- "model_median_scaled": the same, scaled per image by median(true / predicted) over the
  evaluated pixels, which separates shape from scale errors.
- "mono_prior_metric": the simulated monocular prior (`cross.data.derive.mono_prior` with the
  run's `data.mono_prior`, or the default `MonoPriorConfig` when the run has none; experiment
  seed cfg.seed, as training derives it) at its own scale, as training sees it: the row that
  plays the paper's metric DA3 row (tab:kitti-depth). Its per-image scale is unknown to the
  method (log-uniform in [scale_min, scale_max]), so this row mostly measures that scale.
- "mono_prior": the same prior median-aligned per image as "model_median_scaled" is: its
  shape errors alone (gamma, soft edges, noise).

Metrics (`depth_metrics`): AbsRel = mean(|d - d*| / d*) and delta_k = fraction with
max(d / d*, d* / d) < 1.25^k, k = 1, 2, 3, over pixels whose true depth lies in [1, 100] m,
pooled over all pixels of the split (`pool_depth_metrics`). Figure depth_maps.png.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm

from cross.analysis.features import PairFeatures, iter_pairs, run_sources
from cross.data.derive import MonoPriorConfig
from cross.data.derive import mono_prior as derive_mono_prior

MIN_DEPTH_M, MAX_DEPTH_M = 1.0, 100.0
FIGURE = "depth_maps.png"
FIGURE_SAMPLES = 3
ROWS = ("model", "model_median_scaled", "mono_prior_metric", "mono_prior")


def valid_mask(true: np.ndarray, min_depth: float = MIN_DEPTH_M,
               max_depth: float = MAX_DEPTH_M) -> np.ndarray:
    """Pixels whose true depth lies in [min_depth, max_depth] (0 = none is never valid)."""
    true = np.asarray(true, np.float64)
    return np.isfinite(true) & (true >= min_depth) & (true <= max_depth)


def depth_metrics(pred: np.ndarray, true: np.ndarray, min_depth: float = MIN_DEPTH_M,
                  max_depth: float = MAX_DEPTH_M) -> dict:
    """SPEC depth metrics of pred against true (same shape, metres).

    Over pixels with true depth in [min_depth, max_depth]: abs_rel = mean(|d - d*| / d*),
    delta1/2/3 = fraction with max(d / d*, d* / d) < 1.25^k (a prediction <= 0 never
    passes), n = number of those pixels (float; nan metrics when n = 0)."""
    pred = np.asarray(pred, np.float64)
    true = np.asarray(true, np.float64)
    if pred.shape != true.shape:
        raise ValueError(f"depth_metrics: prediction {pred.shape} and truth {true.shape} differ")
    m = valid_mask(true, min_depth, max_depth)
    d, t = pred[m], true[m]
    n = int(m.sum())
    if n == 0:
        return {"abs_rel": math.nan, "delta1": math.nan, "delta2": math.nan,
                "delta3": math.nan, "n": 0.0}
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(d > 0, np.maximum(d / t, t / d), np.inf)
    out = {"abs_rel": float(np.mean(np.abs(d - t) / t))}
    for k in (1, 2, 3):
        out[f"delta{k}"] = float(np.mean(ratio < 1.25 ** k))
    out["n"] = float(n)
    return out


def pool_depth_metrics(parts: list[dict]) -> dict:
    """`depth_metrics` of several images pooled over all their pixels (means weighted by n)."""
    n = sum(p["n"] for p in parts)
    if n == 0:
        return {"abs_rel": math.nan, "delta1": math.nan, "delta2": math.nan,
                "delta3": math.nan, "n": 0.0}
    out = {k: float(sum(p[k] * p["n"] for p in parts if p["n"] > 0) / n)
           for k in ("abs_rel", "delta1", "delta2", "delta3")}
    out["n"] = float(n)
    return out


def median_scale(pred: np.ndarray, true: np.ndarray, min_depth: float = MIN_DEPTH_M,
                 max_depth: float = MAX_DEPTH_M) -> float:
    """median(true / pred) over pixels with true depth in range and pred > 0 (1.0 if none)."""
    pred = np.asarray(pred, np.float64)
    true = np.asarray(true, np.float64)
    m = valid_mask(true, min_depth, max_depth) & (pred > 0)
    return float(np.median(true[m] / pred[m])) if m.any() else 1.0


def median_align(pred: np.ndarray, true: np.ndarray, min_depth: float = MIN_DEPTH_M,
                 max_depth: float = MAX_DEPTH_M) -> np.ndarray:
    """pred scaled by `median_scale` (per-image alignment of a prior without metric scale)."""
    return np.asarray(pred, np.float64) * median_scale(pred, true, min_depth, max_depth)


def mono_prior_of(pair: PairFeatures, seed: int, cfg: MonoPriorConfig) -> np.ndarray:
    """The loader's mono prior of one pair (same inputs: depth and instances at training size)."""
    return derive_mono_prior(pair.ground_depth, pair.ground_instance, seed, pair.sample_id, cfg)


def _figure(shown: list[tuple[PairFeatures, np.ndarray, np.ndarray]], path: Path) -> None:
    matplotlib.use("Agg")

    H, W = shown[0][0].ground_depth.shape
    fig, axes = plt.subplots(len(shown), 5, squeeze=False,
                             figsize=(4 * 1.9 * W / H + 1.0, 1.9 * len(shown) + 0.4),
                             gridspec_kw={"width_ratios": [W / H] * 4 + [0.06]},
                             constrained_layout=True)
    cmap = plt.get_cmap("turbo").with_extremes(bad="0.6")
    for i, (pair, pred, prior) in enumerate(shown):
        valid = valid_mask(pair.ground_depth)
        t = pair.ground_depth[valid]
        lo, hi = (float(t.min()), float(t.max())) if t.size else (MIN_DEPTH_M, MAX_DEPTH_M)
        norm = LogNorm(vmin=lo, vmax=max(hi, lo * 1.01))
        axes[i, 0].imshow(pair.ground_rgb)
        axes[i, 0].set_ylabel(pair.sample_id, fontsize=7)
        for j, (img, title) in enumerate(((pair.ground_depth, "true depth"),
                                          (pred, "predicted"),
                                          (prior, "mono prior (median-aligned)")), start=1):
            im = axes[i, j].imshow(np.ma.masked_where(~valid, np.clip(img, lo, None)), cmap=cmap,
                                   norm=norm)
            if i == 0:
                axes[i, j].set_title(title, fontsize=8)
        fig.colorbar(im, cax=axes[i, 4], label="m (log)")
    axes[0, 0].set_title("RGB", fontsize=8)
    for ax in axes[:, :4].ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"Depth, log colour scale per sample; grey: true depth outside "
                 f"[{MIN_DEPTH_M:g}, {MAX_DEPTH_M:g}] m (not evaluated)", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(run_dir: Path, data_root: Path, split: str, *, out_dir: Path,
        max_samples: int | None = None, progress: bool = False) -> dict:
    """Depth metrics of the run's stride-1 prediction and of the mono prior on `split`.

    Rows "model", "model_median_scaled", "mono_prior_metric", "mono_prior"; metrics abs_rel,
    delta1, delta2, delta3 (pooled over all evaluated pixels of the split)."""
    run_dir, data_root, out_dir = Path(run_dir), Path(data_root), Path(out_dir)
    cfg, device, sources = run_sources(run_dir, with_backbone=False, with_untrained=False)
    mono_cfg = cfg.data.mono_prior or MonoPriorConfig()
    parts = {r: [] for r in ROWS}
    shown = []
    camera = None
    for pair in iter_pairs(cfg, data_root, split, sources, device, run_dir=run_dir,
                           max_samples=max_samples, progress=progress):
        camera = pair.ground_camera
        true = pair.ground_depth
        pred = pair.sources["trained"].depth
        raw_prior = mono_prior_of(pair, cfg.seed, mono_cfg)
        prior = median_align(raw_prior, true)
        parts["model"].append(depth_metrics(pred, true))
        parts["model_median_scaled"].append(depth_metrics(median_align(pred, true), true))
        parts["mono_prior_metric"].append(depth_metrics(raw_prior, true))
        parts["mono_prior"].append(depth_metrics(prior, true))
        if len(shown) < FIGURE_SAMPLES:
            shown.append((pair, pred, prior))
    if not shown:
        raise ValueError(f"{data_root}: split '{split}' has no samples to analyse.")
    pooled = {r: pool_depth_metrics(parts[r]) for r in ROWS}
    n_pix = int(pooled["model"].pop("n"))
    for r in ROWS[1:]:
        pooled[r].pop("n")
    out_dir.mkdir(parents=True, exist_ok=True)
    _figure(shown, out_dir / FIGURE)
    kind = "z-depth" if camera.depth_kind == "z" else "range"
    prior_src = ("the run's data.mono_prior" if cfg.data.mono_prior
                 else "the default MonoPriorConfig")
    return {
        "rows": pooled,
        "figures": [FIGURE],
        "notes": (f"Stride-1 predicted metric depth ('model'; {camera.model} {kind}, the dataset's "
                  f"convention) and the simulated mono prior ({prior_src}) against exact depth "
                  f"over {n_pix} pixels with true depth in [1, 100] m of {len(parts['model'])} "
                  f"'{split}' images; 'mono_prior_metric' is the prior at its own scale, "
                  "'mono_prior' and 'model_median_scaled' are scaled per image by "
                  "median(true / prediction)."),
    }
