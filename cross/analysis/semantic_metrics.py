"""The stable-semantics metrics (cross/analysis/semantics.py), pure numpy, for any features:
class prototypes and their cosine matrix, R@1 and CSS; seeded k-means++ and the Hungarian
cluster-to-class mapping, mIoU and pixel accuracy; joint PCA."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from simworld.classes import ANALYSIS_CLASSES, CLASSES

CLASS_NAMES = tuple(CLASSES[c] for c in ANALYSIS_CLASSES)
N_COMPONENTS = 3




def l2_normalize(x: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Rows of x (n, D) scaled to unit length (zero rows stay zero)."""
    x = np.asarray(x, np.float64)
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), eps)


def pca(x: np.ndarray, n_components: int = N_COMPONENTS) -> tuple[np.ndarray, np.ndarray]:
    """PCA of x (n, D) by numpy SVD of the centred data -> mean (D,), components (k, D).

    Component signs are fixed (largest-magnitude loading positive) so results are reproducible
    across LAPACK builds. Fewer than k components when D < k (or n < k)."""
    x = np.asarray(x, np.float64)
    mean = x.mean(0)
    _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
    comps = vt[:n_components]
    sign = np.sign(comps[np.arange(len(comps)), np.abs(comps).argmax(1)])
    return mean, comps * np.where(sign == 0, 1.0, sign)[:, None]


def _kmeans_pp(x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding: first centre uniform, then each with probability ~ squared distance."""
    n = len(x)
    centres = [x[rng.integers(n)]]
    d2 = ((x - centres[0]) ** 2).sum(1)
    for _ in range(1, k):
        total = d2.sum()
        i = rng.choice(n, p=d2 / total) if total > 0 else rng.integers(n)
        centres.append(x[i])
        d2 = np.minimum(d2, ((x - x[i]) ** 2).sum(1))
    return np.stack(centres)


def _assign(x: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d2 = (x ** 2).sum(1)[:, None] - 2 * x @ centres.T + (centres ** 2).sum(1)[None]
    lab = d2.argmin(1)
    return lab, np.maximum(d2[np.arange(len(x)), lab], 0.0)


def kmeans(x: np.ndarray, k: int, rng: np.random.Generator, iters: int = 100,
           tol: float = 1e-8, n_init: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Lloyd's k-means of x (n, D) -> cluster ids (n,) int64 in [0, k), centres (k, D).

    `n_init` k-means++ starts drawn from `rng` in turn, each run for at most `iters` Lloyd
    iterations or until no centre moves more than `tol`; the start with the least inertia
    (sum of squared distances) wins. An emptied cluster is moved to the point farthest from
    its centre. Needs n >= k."""
    x = np.asarray(x, np.float64)
    if len(x) < k:
        raise ValueError(f"k-means needs at least k = {k} points, got {len(x)}")
    best = None
    for _ in range(n_init):
        centres = _kmeans_pp(x, k, rng)
        for _ in range(iters):
            lab, d2 = _assign(x, centres)
            new = centres.copy()
            for c in range(k):
                members = lab == c
                if members.any():
                    new[c] = x[members].mean(0)
                else:  # empty: take the worst-fitted point
                    far = int(d2.argmax())
                    new[c], d2[far] = x[far], 0.0
            shift = np.abs(new - centres).max()
            centres = new
            if shift <= tol:
                break
        lab, d2 = _assign(x, centres)
        inertia = float(d2.sum())
        if best is None or inertia < best[0]:
            best = (inertia, lab, centres)
    return best[1].astype(np.int64), best[2]


def hungarian_mapping(labels: np.ndarray, clusters: np.ndarray,
                      classes=ANALYSIS_CLASSES, n_clusters: int | None = None) -> np.ndarray:
    """Cluster id -> class id (n_clusters,) maximising the overlap sum (linear_sum_assignment).

    labels (n,) class ids, clusters (n,) ids in [0, n_clusters). A cluster left without a class
    (n_clusters > len(classes)) maps to -1."""
    labels, clusters = np.asarray(labels), np.asarray(clusters)
    k = int(n_clusters if n_clusters is not None else clusters.max() + 1)
    overlap = np.zeros((k, len(classes)))
    for j, c in enumerate(classes):
        overlap[:, j] = np.bincount(clusters[labels == c], minlength=k)[:k]
    rows, cols = linear_sum_assignment(overlap, maximize=True)
    mapping = np.full(k, -1, np.int64)
    mapping[rows] = np.asarray(classes)[cols]
    return mapping


def segmentation_scores(labels: np.ndarray, clusters: np.ndarray, classes=ANALYSIS_CLASSES,
                        mapping: np.ndarray | None = None) -> dict:
    """mIoU and pixel accuracy of clusters (n,) against labels (n,) over `classes`.

    Clusters are mapped to classes by `mapping` (cluster id -> class id; default: the
    Hungarian mapping of these pixels). Pixels whose label is not in `classes` are left out.
    IoU_c = |pred c and true c| / |pred c or true c|; mIoU averages the classes with a non-empty
    union (nan if none). Returns {"miou", "acc", "n"}."""
    labels, clusters = np.asarray(labels), np.asarray(clusters)
    keep = np.isin(labels, classes)
    labels, clusters = labels[keep], clusters[keep]
    if mapping is None:
        mapping = hungarian_mapping(labels, clusters, classes,
                                    int(clusters.max()) + 1 if len(clusters) else 1)
    pred = np.asarray(mapping)[clusters] if len(clusters) else clusters
    ious = []
    for c in classes:
        union = np.sum((pred == c) | (labels == c))
        if union:
            ious.append(np.sum((pred == c) & (labels == c)) / union)
    n = len(labels)
    return {"miou": float(np.mean(ious)) if ious else math.nan,
            "acc": float(np.mean(pred == labels)) if n else math.nan, "n": float(n)}


def hungarian_accuracy(labels: np.ndarray, clusters: np.ndarray, classes=ANALYSIS_CLASSES) -> float:
    """Pixel accuracy after the Hungarian cluster-to-class mapping."""
    return segmentation_scores(labels, clusters, classes)["acc"]


def class_sums(feats: np.ndarray, labels: np.ndarray,
               classes=ANALYSIS_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """Per-class feature sums (C, D) float64 and pixel counts (C,) of feats (n, D) / labels (n,)."""
    feats = np.asarray(feats, np.float64)
    labels = np.asarray(labels).reshape(-1)
    sums = np.stack([feats[labels == c].sum(0) for c in classes])
    counts = np.array([np.sum(labels == c) for c in classes], np.float64)
    return sums, counts


def prototypes_from_sums(sums: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Means (C, D) (nan rows for absent classes) and the present mask (C,) bool."""
    present = counts > 0
    protos = np.full(sums.shape, np.nan)
    protos[present] = sums[present] / counts[present, None]
    return protos, present


def class_prototypes(feats: np.ndarray, labels: np.ndarray,
                     classes=ANALYSIS_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """Mean feature of each class: feats (n, D) with labels (n,), or a map (D, H, W) with
    labels (H, W). Returns prototypes (C, D) (nan rows for classes absent from `labels`) and
    the present mask (C,)."""
    feats = np.asarray(feats)
    if feats.ndim == 3:
        feats = feats.reshape(feats.shape[0], -1).T
    return prototypes_from_sums(*class_sums(feats, labels, classes))


def cosine_matrix(a: np.ndarray, b: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """S_ij = cos(a_i, b_j) for a (C, D), b (C', D) -> (C, C')."""
    return l2_normalize(a, eps) @ l2_normalize(b, eps).T


def css_and_recall(S: np.ndarray) -> dict:
    """R@1 both ways and CSS of a square cosine matrix S (C, C), rows ground, columns satellite,
    row / column i the same class (C >= 2).

    r1_g2s: fraction of rows whose largest entry is on the diagonal; r1_s2g: same over columns;
    css = mean(diag S) - mean(off-diagonal S) (the paper's CSS)."""
    S = np.asarray(S, np.float64)
    C = S.shape[0]
    if S.shape != (C, C) or C < 2:
        raise ValueError(f"css_and_recall needs a square matrix with >= 2 classes, got {S.shape}")
    diag = np.diag(S)
    off = (S.sum() - diag.sum()) / (C * (C - 1))
    idx = np.arange(C)
    return {"r1_g2s": float(np.mean(S.argmax(1) == idx)),
            "r1_s2g": float(np.mean(S.argmax(0) == idx)),
            "css": float(diag.mean() - off)}


def pair_consistency(g_protos: np.ndarray, g_present: np.ndarray, s_protos: np.ndarray,
                     s_present: np.ndarray) -> tuple[np.ndarray, dict | None]:
    """One pair: the full S (C, C) (nan where a class is absent from either view) and the
    metrics over the classes present in both (None when fewer than two are)."""
    both = g_present & s_present
    S = np.full((len(both), len(both)), np.nan)
    if not both.any():
        return S, None
    sub = cosine_matrix(g_protos[both], s_protos[both])
    S[np.ix_(both, both)] = sub
    return S, (css_and_recall(sub) if both.sum() >= 2 else None)


class PixelSample:
    """A uniform sample without replacement of at most `m` items from a stream.

    Every offered item gets a key uniform in [0, 1) from the seeded generator (in offer order);
    the m smallest keys are kept, so the result is a uniform m-subset of everything offered and
    depends only on the order of the stream. `offer(n)` returns the indices of the new items
    still in the running (their columns go to `push`); `columns()` returns the sample ordered by
    key."""

    def __init__(self, m: int, rng: np.random.Generator):
        self.m, self.rng = int(m), rng
        self.keys = np.empty(0)
        self.cols: dict[str, np.ndarray] = {}
        self._pending = None

    def offer(self, n: int) -> np.ndarray:
        k = self.rng.random(n)
        sel = np.flatnonzero(k < self.keys.max()) if len(self.keys) >= self.m else np.arange(n)
        self._pending = k[sel]
        return sel

    def push(self, **cols: np.ndarray) -> None:
        keys = np.concatenate([self.keys, self._pending])
        for name, a in cols.items():
            old = self.cols.get(name)
            self.cols[name] = a if old is None else np.concatenate([old, a])
        if len(keys) > self.m:
            keep = np.sort(np.argpartition(keys, self.m - 1)[:self.m])
            keys = keys[keep]
            self.cols = {k: v[keep] for k, v in self.cols.items()}
        self.keys, self._pending = keys, None

    def columns(self) -> dict[str, np.ndarray]:
        order = np.argsort(self.keys, kind="stable")
        return {k: v[order] for k, v in self.cols.items()}


def cluster_segmentation(feats: np.ndarray, labels: np.ndarray, views: np.ndarray,
                         rng: np.random.Generator, k: int = len(ANALYSIS_CLASSES),
                         classes=ANALYSIS_CLASSES) -> dict:
    """Joint PCA (3) + k-means (k) + one Hungarian mapping over pixels of both views.

    feats (n, D), labels (n,) class ids in `classes`, views (n,) 0 ground / 1 satellite.
    Returns seg_miou, seg_acc (pooled) and per view seg_miou_ground, seg_miou_sat, seg_acc_ground,
    seg_acc_sat (same mapping; SPEC section 5: mIoU and pixel accuracy per view)."""
    x = l2_normalize(feats)
    mean, comps = pca(x, N_COMPONENTS)
    z = (x - mean) @ comps.T
    clusters, _ = kmeans(z, k, rng)
    mapping = hungarian_mapping(labels, clusters, classes, k)
    pooled = segmentation_scores(labels, clusters, classes, mapping)
    g = segmentation_scores(labels[views == 0], clusters[views == 0], classes, mapping)
    s = segmentation_scores(labels[views == 1], clusters[views == 1], classes, mapping)
    return {"seg_miou": pooled["miou"], "seg_acc": pooled["acc"],
            "seg_miou_ground": g["miou"], "seg_miou_sat": s["miou"],
            "seg_acc_ground": g["acc"], "seg_acc_sat": s["acc"]}
