"""Stable semantics (paper Sec. "Stable Semantics", SPEC section 5) with exact class labels.

Over the paper's four classes (road, building, tree, developed; `simworld.classes.
ANALYSIS_CLASSES`), for each feature source of `features.run_sources` ("trained",
"untrained", "backbone" for a pretrained encoder):

- Semantic consistency: per pair, the stride-1 features of each class are mean-pooled in each
  view (`class_prototypes`; a class absent from either view is left out for that pair), S =
  cosine(ground prototypes, satellite prototypes) (`cosine_matrix`), R@1 in both directions
  and CSS = mean(diag S) - mean(off-diag S) (`css_and_recall`), averaged over the pairs with at
  least two classes present in both views (the others have no off-diagonal).
- Unsupervised segmentation: a seeded uniform sample of at most `max_pixels` pixels of the four
  classes, pooled over both views and all pairs (`PixelSample`); per-pixel L2 normalisation
  (the model compares embeddings by cosine), joint PCA to 3 components (`pca`: numpy SVD of the
  centred features), k-means with k = 4 (`kmeans`: k-means++ from a seeded generator), one
  Hungarian cluster-to-class mapping maximising the pooled overlap (`hungarian_mapping`), then
  mIoU and pixel accuracy over the sampled pixels (`segmentation_scores`), pooled and per view.
  Pixels of the other classes (void, terrain, vehicle) are left out.

The metric functions (cross/analysis/semantic_metrics.py) are pure numpy, so they apply to any
features. `run(...)`: the shared
analysis interface (cross/analysis/__init__.py); figures semantics_pca.png and
semantics_similarity.png.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch

from simworld.classes import ANALYSIS_CLASSES

from cross.analysis.features import PairFeatures, ViewFeatures, iter_pairs, run_sources
from cross.analysis.semantic_metrics import (
    CLASS_NAMES, N_COMPONENTS, PixelSample, cluster_segmentation, l2_normalize, pair_consistency,
    pca, prototypes_from_sums,
)

PCA_FIGURE, SIM_FIGURE = "semantics_pca.png", "semantics_similarity.png"
FIGURE_SAMPLES = 3


# ---------------------------------------------------------------------------------------------
# streaming over a split


def view_class_sums(view: ViewFeatures, labels: np.ndarray,
                    classes=ANALYSIS_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """`class_sums` of a view's stride-1 features (computed in row blocks on its device)."""
    lab = torch.as_tensor(np.asarray(labels).astype(np.int64), device=view.emb.device)
    D = view.emb.shape[0]
    sums = torch.zeros(len(classes), D, dtype=torch.float64, device=view.emb.device)
    for r0, chunk in view.rows():
        block = lab[r0:r0 + chunk.shape[1]]
        for j, c in enumerate(classes):
            m = block == c
            if m.any():
                sums[j] += chunk[:, m].double().sum(1)
    counts = np.array([np.sum(labels == c) for c in classes], np.float64)
    return sums.cpu().numpy(), counts


class _Accumulator:
    """Per-source running results: the pairs' metrics and S matrices."""

    def __init__(self):
        self.pair_metrics: list[dict] = []
        self.S: list[np.ndarray] = []


def _alpha(rel: torch.Tensor | None) -> np.ndarray | None:
    """Transparency from reliability logits: exp(r - max r), the softmax weight the matching
    gives a pixel relative to the view's most reliable one."""
    if rel is None:
        return None
    r = rel.float().cpu().numpy()
    return np.exp(r - r.max())


def pair_pca_rgb(g: ViewFeatures, s: ViewFeatures, rng: np.random.Generator,
                 fit_pixels: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """One pair's joint PCA (fit on a seeded sample of both views' L2-normalised stride-1
    pixels) to RGB, min-max scaled per channel jointly -> (Hg, Wg, 3), (S, S, 3) in [0, 1]."""
    n_g, n_s = g.size[0] * g.size[1], s.size[0] * s.size[1]
    pick = rng.choice(n_g + n_s, size=min(fit_pixels, n_g + n_s), replace=False)
    pick.sort()
    fit = np.concatenate([g.sample(pick[pick < n_g]), s.sample(pick[pick >= n_g] - n_g)])
    mean, comps = pca(l2_normalize(fit), N_COMPONENTS)
    mean_t = torch.as_tensor(mean, dtype=torch.float64)
    comps_t = torch.as_tensor(comps, dtype=torch.float64)

    def project(view: ViewFeatures) -> np.ndarray:
        out = []
        for _, chunk in view.rows():
            f = chunk.double().cpu().permute(1, 2, 0)                       # (r, W, D)
            f = f / f.norm(dim=-1, keepdim=True).clamp_min(1e-12)
            out.append(((f - mean_t) @ comps_t.T).numpy())
        z = np.concatenate(out, 0)
        if z.shape[-1] < 3:  # fewer components than channels (tiny feature dims)
            z = np.concatenate([z, np.zeros(z.shape[:2] + (3 - z.shape[-1],))], -1)
        return z

    zg, zs = project(g), project(s)
    both = np.concatenate([zg.reshape(-1, 3), zs.reshape(-1, 3)])
    lo, hi = both.min(0), both.max(0)
    scale = np.where(hi > lo, hi - lo, 1.0)
    return np.clip((zg - lo) / scale, 0, 1), np.clip((zs - lo) / scale, 0, 1)


def _over_white(rgb: np.ndarray, alpha: np.ndarray | None) -> np.ndarray:
    if alpha is None:
        return rgb
    a = alpha[..., None]
    return np.clip(a * rgb + (1 - a), 0.0, 1.0)


def _pca_figure(pairs: list[PairFeatures], names: list[str], path: Path, seed: int) -> None:
    """RGB row, then per source a row of each pair's joint-PCA colours (ground | satellite);
    "trained" twice: with its reliability as transparency over white (the paper) and opaque."""
    matplotlib.use("Agg")

    panels = []   # (row label, source, with alpha)
    for name in names:
        if name == "trained":
            panels.append(("trained, alpha =\nreliability", name, True))
        panels.append((name, name, False))
    Hg, Wg = pairs[0].ground_semantic.shape
    ratios = [Wg / Hg, 1.0] * len(pairs)
    fig, axes = plt.subplots(1 + len(panels), 2 * len(pairs), squeeze=False,
                             figsize=(1.6 * sum(ratios) + 1.0, 1.8 * (1 + len(panels))),
                             gridspec_kw={"width_ratios": ratios})
    rng = np.random.default_rng(seed)
    for j, p in enumerate(pairs):
        axes[0, 2 * j].imshow(p.ground_rgb)
        axes[0, 2 * j + 1].imshow(p.sat_rgb)
        axes[0, 2 * j].set_title(f"{p.sample_id} ground", fontsize=7)
        axes[0, 2 * j + 1].set_title("satellite", fontsize=7)
        colours = {}
        for name in names:
            out = p.sources[name]
            colours[name] = pair_pca_rgb(out.ground, out.sat, rng)
        rel = p.sources["trained"]
        for i, (_, name, with_alpha) in enumerate(panels, start=1):
            g_rgb, s_rgb = colours[name]
            if with_alpha:
                g_rgb = _over_white(g_rgb, _alpha(rel.ground.rel))
                s_rgb = _over_white(s_rgb, _alpha(rel.sat.rel))
            axes[i, 2 * j].imshow(g_rgb)
            axes[i, 2 * j + 1].imshow(s_rgb)
    for i, label in enumerate(["RGB"] + [p[0] for p in panels]):
        axes[i, 0].set_ylabel(label, fontsize=8)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("Joint PCA of each pair's L2-normalised stride-1 features (3 components -> RGB, "
                 "min-max per channel over both views); alpha = exp(r - max r), the trained "
                 "model's softmax weight relative to the view's most reliable pixel", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _similarity_figure(mean_S: dict[str, np.ndarray], path: Path) -> None:
    matplotlib.use("Agg")

    names = list(mean_S)
    fig, axes = plt.subplots(1, len(names), squeeze=False, figsize=(3.6 * len(names) + 1, 3.4),
                             constrained_layout=True)
    for i, (ax, name) in enumerate(zip(axes[0], names)):
        S = mean_S[name]
        im = ax.imshow(np.ma.masked_invalid(S), vmin=-1, vmax=1, cmap="RdBu_r")
        for (a, b), v in np.ndenumerate(S):
            if np.isfinite(v):
                ax.text(b, a, f"{v:.3f}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(CLASS_NAMES)), CLASS_NAMES, rotation=45, fontsize=7)
        ax.set_yticks(range(len(CLASS_NAMES)), CLASS_NAMES if i == 0 else [], fontsize=7)
        ax.set_xlabel("satellite prototype", fontsize=7)
        if i == 0:
            ax.set_ylabel("ground prototype", fontsize=7)
        ax.set_title(name, fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8)
    fig.suptitle("Mean cosine S of class prototypes over pairs (blank: never in both views)",
                 fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _mean_matrix(mats: list[np.ndarray]) -> np.ndarray:
    C = len(ANALYSIS_CLASSES)
    if not mats:
        return np.full((C, C), np.nan)
    stack = np.stack(mats)
    finite = np.isfinite(stack)
    n = finite.sum(0)
    total = np.where(finite, stack, 0.0).sum(0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def run(run_dir: Path, data_root: Path, split: str, *, out_dir: Path,
        max_samples: int | None = None, progress: bool = False, seed: int = 0,
        max_pixels: int = 50_000) -> dict:
    """Semantic consistency and unsupervised segmentation of each feature source on `split`.

    Rows "trained", "untrained" (and "backbone" for a pretrained encoder); metrics seg_miou,
    seg_acc, seg_miou_ground, seg_miou_sat, seg_acc_ground, seg_acc_sat, r1_g2s, r1_s2g, css.
    `seed` drives the pixel sample, k-means and the figures' PCA fit."""
    run_dir, data_root, out_dir = Path(run_dir), Path(data_root), Path(out_dir)
    cfg, device, sources = run_sources(run_dir)
    names = list(sources)
    acc = {n: _Accumulator() for n in names}
    sample = PixelSample(max_pixels, np.random.default_rng(seed))
    shown: list[PairFeatures] = []
    n_pairs = 0
    for pair in iter_pairs(cfg, data_root, split, sources, device, run_dir=run_dir,
                           max_samples=max_samples, progress=progress):
        n_pairs += 1
        if len(shown) < FIGURE_SAMPLES:
            shown.append(pair)
        cand = [np.flatnonzero(np.isin(lab.reshape(-1), ANALYSIS_CLASSES))
                for lab in (pair.ground_semantic, pair.sat_semantic)]
        sel = sample.offer(len(cand[0]) + len(cand[1]))
        in_g = sel[sel < len(cand[0])]
        in_s = sel[sel >= len(cand[0])] - len(cand[0])
        flat_g, flat_s = cand[0][in_g], cand[1][in_s]
        cols = {"label": np.concatenate([pair.ground_semantic.reshape(-1)[flat_g],
                                         pair.sat_semantic.reshape(-1)[flat_s]]),
                "view": np.concatenate([np.zeros(len(flat_g), np.int8),
                                        np.ones(len(flat_s), np.int8)])}
        for name in names:
            out = pair.sources[name]
            g_protos, g_present = prototypes_from_sums(*view_class_sums(out.ground,
                                                                        pair.ground_semantic))
            s_protos, s_present = prototypes_from_sums(*view_class_sums(out.sat,
                                                                        pair.sat_semantic))
            S, m = pair_consistency(g_protos, g_present, s_protos, s_present)
            acc[name].S.append(S)
            if m is not None:
                acc[name].pair_metrics.append(m)
            cols[f"feat:{name}"] = np.concatenate([out.ground.sample(flat_g),
                                                   out.sat.sample(flat_s)])
        sample.push(**cols)
    if n_pairs == 0:
        raise ValueError(f"{data_root}: split '{split}' has no samples to analyse.")
    pix = sample.columns()
    rows = {}
    for name in names:
        if len(pix["label"]) >= len(ANALYSIS_CLASSES):
            row = cluster_segmentation(pix[f"feat:{name}"], pix["label"].astype(np.int64),
                                       pix["view"], np.random.default_rng(seed))
        else:
            row = dict.fromkeys(("seg_miou", "seg_acc", "seg_miou_ground", "seg_miou_sat",
                                 "seg_acc_ground", "seg_acc_sat"), math.nan)
        pm = acc[name].pair_metrics
        for key in ("r1_g2s", "r1_s2g", "css"):
            row[key] = float(np.mean([m[key] for m in pm])) if pm else math.nan
        rows[name] = row
    out_dir.mkdir(parents=True, exist_ok=True)
    _pca_figure(shown, names, out_dir / PCA_FIGURE, seed)
    _similarity_figure({n: _mean_matrix(acc[n].S) for n in names}, out_dir / SIM_FIGURE)
    n_used = len(acc[names[0]].pair_metrics)
    rows_text = ", ".join(f'"{n}"' for n in names)
    return {
        "rows": rows,
        "figures": [PCA_FIGURE, SIM_FIGURE],
        "notes": (f"Rows {rows_text}: the best checkpoint, the same architecture at its seeded "
                  "initialisation" + (", the frozen backbone's last map upsampled" if
                                      "backbone" in names else "")
                  + f"; exact labels of {', '.join(CLASS_NAMES)} on {n_pairs} pairs of "
                  f"'{split}'. R@1/CSS over the {n_used} pairs with >= 2 classes in both views; "
                  f"segmentation on {len(pix['label'])} seeded pixels of both views: L2-"
                  "normalised features, joint PCA (3 components), k-means (k = 4), one "
                  "Hungarian mapping."),
    }
