"""Oracle swaps: replace parts of CROSS's prediction by exact ground truth (testbed-only).

Each swap acts on the `Prepared` of `model.prepare(batch)` (cross/models/cross_model.py), keeps
the model's node selection (same uv) and rewrites what scoring reads:

- `depth`: node depth = the true depth (batch 'ground_depth': z-depth pinhole, range equirect)
  at the node's pixel, i.e. the full-resolution pixel containing uv (floor); where the truth is
  0 (sky, nothing hit) the predicted depth stays. points_cam is re-back-projected.
- `semantics`: node embeddings and satellite embedding maps become one-hot class vectors over
  the SPEC class ids 0..6 (`simworld.classes`), void -> the zero vector (cosine 0). Node
  classes from 'ground_semantic' at the node pixel; satellite maps of each scale from
  'sat_semantic' resampled nearest (the source pixel containing the map pixel's centre, as the
  loader resizes). Embedding size becomes 7 in both views.
- `reliability`: reliability logits from the true classes, in both views: 0 for static classes,
  -10 for vehicle (transient) and void.

The per-scale ground maps of `Prepared.ground` are swapped the same way (they sit at map pixel
centres, whose nearest full-resolution pixel is the node pixel), so a swapped `Prepared` is
self-consistent; logvar is kept. `apply_swaps` builds new objects and never writes into the
model's tensors.

`run(...)`: the shared analysis interface (cross/analysis/__init__.py): rows "none", "depth",
"semantics", "reliability", "all" of SPEC section 5 metrics, and a bar chart (oracle.png).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from simworld.classes import CLASSES, TRANSIENT_CLASSES, VOID

from cross.data.batch import Batch
from cross.data.loader import collate
from cross.data.resize import nearest_index
from cross.evaluation.config import EvalSetting, search_config
from cross.evaluation.metrics import flat_metrics, pose_errors
from cross.evaluation.predict import EVAL_KEYS, eval_dataset
from cross.models.alignment import backproject
from cross.models.cross_model import GroundMaps, Prepared
from cross.models.inference import localize
from cross.models.nodes import sample_at_nodes
from cross.train.run_folder import load_run

SWAPS = ("depth", "semantics", "reliability")
ROWS = {"none": set(), "depth": {"depth"}, "semantics": {"semantics"},
        "reliability": {"reliability"}, "all": set(SWAPS)}
ORACLE_KEYS = EVAL_KEYS + ("ground_depth", "ground_semantic", "sat_semantic")
NUM_CLASSES = max(CLASSES) + 1
STATIC_LOGIT, UNRELIABLE_LOGIT = 0.0, -10.0
FIGURE = "oracle.png"


# ---------------------------------------------------------------------------------------------
# pure tensor functions


def resize_labels(labels: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Nearest resize (B, H, W) -> (B, height, width): the source pixel containing each centre."""
    H, W = labels.shape[-2:]
    rows = torch.from_numpy(nearest_index(H, height)).to(labels.device)
    cols = torch.from_numpy(nearest_index(W, width)).to(labels.device)
    return labels[:, rows[:, None], cols[None, :]]


def class_onehot(cls: torch.Tensor, dtype=torch.float32) -> torch.Tensor:
    """Class ids (...) long -> one-hot (..., NUM_CLASSES); void gives the zero vector."""
    out = torch.nn.functional.one_hot(cls, NUM_CLASSES).to(dtype)
    out[..., VOID] = 0
    return out


def class_reliability(cls: torch.Tensor, dtype=torch.float32) -> torch.Tensor:
    """Class ids (...) long -> reliability logits (...): 0 static, -10 void or transient."""
    bad = cls == VOID
    for c in TRANSIENT_CLASSES:
        bad = bad | (cls == c)
    out = torch.full(cls.shape, STATIC_LOGIT, dtype=dtype, device=cls.device)
    return out.masked_fill(bad, UNRELIABLE_LOGIT)


def oracle_node_depth(uv: torch.Tensor, depth_pred: torch.Tensor,
                      ground_depth: torch.Tensor) -> torch.Tensor:
    """Node depth (B, N): true depth (B, 1, H, W) at the node pixels, predicted where it is 0."""
    true = sample_at_nodes(ground_depth[:, 0], uv).to(depth_pred.dtype)
    return torch.where(true > 0, true, depth_pred)


def oracle_depth_map(depth_pred: torch.Tensor, ground_depth: torch.Tensor) -> torch.Tensor:
    """One scale's depth map (B, 1, h, w): true depth (B, 1, H, W) resized, predicted where 0."""
    h, w = depth_pred.shape[-2:]
    true = resize_labels(ground_depth[:, 0], h, w)[:, None].to(depth_pred.dtype)
    return torch.where(true > 0, true, depth_pred)


def class_maps(labels: torch.Tensor, sizes: list[tuple[int, int]],
               dtype=torch.float32) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """Labels (B, H, W) -> per size (h, w): one-hot maps (B, C, h, w), logits (B, 1, h, w)."""
    embs, rels = [], []
    for h, w in sizes:
        cls = resize_labels(labels, h, w)
        embs.append(class_onehot(cls, dtype).permute(0, 3, 1, 2).contiguous())
        rels.append(class_reliability(cls, dtype)[:, None])
    return embs, rels


# ---------------------------------------------------------------------------------------------
# swaps on a Prepared


def _need(batch: Batch, key: str) -> torch.Tensor:
    value = getattr(batch, key)
    if value is None:
        raise KeyError(f"batch is missing key '{key}' that the oracle swaps need; load the "
                       f"dataset with keys including {ORACLE_KEYS[-3:]}")
    return value


def _labels(batch: Batch, key: str) -> torch.Tensor:
    lab = _need(batch, key).long()
    if lab.numel() and (lab.min() < 0 or lab.max() >= NUM_CLASSES):
        raise ValueError(f"batch.{key} holds class id {int(lab.max())} outside the SPEC "
                         f"table 0..{NUM_CLASSES - 1}")
    return lab


def apply_swaps(prep: Prepared, batch: Batch, swaps: set[str]) -> Prepared:
    """A new `Prepared` with the named parts (subset of SWAPS) replaced by ground truth.

    batch: the one `prep` was prepared from, plus 'ground_depth' (B, 1, H, W),
    'ground_semantic' (B, H, W) and 'sat_semantic' (B, S, S) for the swaps that read them.
    """
    unknown = set(swaps) - set(SWAPS)
    if unknown:
        raise ValueError(f"unknown oracle swap(s) {sorted(unknown)}; expected a subset of {SWAPS}")
    g, nodes, target = prep.ground, prep.nodes, prep.target
    emb, rel, depth = list(g.emb), list(g.rel), list(g.depth)
    n_emb, n_rel, n_depth = nodes.emb, nodes.rel, nodes.depth
    t_emb, t_rel = list(target.emb), list(target.rel)
    points = prep.points_cam
    H, W = batch.ground.shape[-2:]
    if "depth" in swaps:
        gd = _need(batch, "ground_depth")
        n_depth = oracle_node_depth(nodes.uv, nodes.depth, gd)
        depth = [oracle_depth_map(d, gd) for d in depth]
        points = backproject(nodes.uv, n_depth, batch.ground_camera)
    if swaps & {"semantics", "reliability"}:
        gs, ss = _labels(batch, "ground_semantic"), _labels(batch, "sat_semantic")
        node_cls = sample_at_nodes(gs, nodes.uv)
        dt = n_rel.dtype
        g_emb, g_rel = class_maps(gs, [tuple(m.shape[-2:]) for m in emb], dt)
        s_emb, s_rel = class_maps(ss, [tuple(m.shape[-2:]) for m in t_emb], dt)
        if "semantics" in swaps:
            n_emb, emb, t_emb = class_onehot(node_cls, dt), g_emb, s_emb
        if "reliability" in swaps:
            n_rel, rel, t_rel = class_reliability(node_cls, dt), g_rel, s_rel
    ground = GroundMaps(emb, rel, depth, list(g.logvar))
    new_nodes = dataclasses.replace(nodes, emb=n_emb, rel=n_rel, depth=n_depth)
    new_target = dataclasses.replace(target, emb=t_emb, rel=t_rel)
    return Prepared(ground, new_nodes, points, prep.cam_z, new_target)


# ---------------------------------------------------------------------------------------------
# the analysis


def _figure(rows: dict, init_median: float, title: str, path: Path) -> None:
    matplotlib.use("Agg")

    names = list(rows)
    vals = [rows[n]["loc_median_m"] for n in names]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.bar(names, vals, color=["0.5"] + ["C0"] * (len(names) - 2) + ["C2"])
    ax.axhline(init_median, color="C3", ls="--", lw=1, label=f"initial pose ({init_median:.1f} m)")
    for i, v in enumerate(vals):
        ax.text(i, v, f"{v:.2f}", ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("median localization error (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@torch.no_grad()
def run(run_dir: Path, data_root: Path, split: str, *, out_dir: Path,
        max_samples: int | None = None, progress: bool = False,
        setting: EvalSetting | None = None) -> dict:
    """Localize `split` with each oracle swap under the run's first eval setting (or `setting`).

    Rows: "none" (the model), "depth", "semantics", "reliability", "all": SPEC metrics
    flattened (loc_recall_1 ...) plus search_miss_rate, the share of samples whose true pose
    scores higher than the pose the search returned (a search failure, not a scoring one).
    """
    run_dir, data_root, out_dir = Path(run_dir), Path(data_root), Path(out_dir)
    cfg, model, _, device = load_run(run_dir, "best")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    setting = setting or cfg.eval.settings[0]
    scfg = search_config(cfg.eval.search, setting)
    ds = eval_dataset(cfg.data, cfg.eval, data_root, split, setting,
                      run_dir if cfg.data.cache else None,
                      keys=ORACLE_KEYS)
    if max_samples is not None and max_samples < len(ds):
        ds = Subset(ds, range(max_samples))
    loader = DataLoader(ds, batch_size=cfg.eval.batch_size, shuffle=False, collate_fn=collate,
                        num_workers=cfg.data.num_workers)
    if progress:
        loader = tqdm(loader, desc=f"oracle {split} {setting.name}", unit="batch", leave=False)
    preds = {name: [] for name in ROWS}
    misses = {name: [] for name in ROWS}
    trues, inits = [], []
    for batch in loader:
        batch = batch.to(device)
        prep = model.prepare(batch)
        for name, swaps in ROWS.items():
            swapped = apply_swaps(prep, batch, swaps)
            res = localize(model, batch, scfg, prep=swapped)
            s_true = model.score(swapped, batch.pose_true[:, None], scfg.chunk_size)[0][:, 0]
            preds[name].append(res.pose.double().cpu().numpy())
            misses[name].append((s_true > res.score + 1e-6).double().cpu().numpy())
        trues.append(batch.pose_true.double().cpu().numpy())
        inits.append(batch.pose_init.double().cpu().numpy())
    if not trues:
        raise ValueError(f"{data_root}: split '{split}' has no samples to evaluate")
    true = np.concatenate(trues)
    rows = {}
    for name in ROWS:
        rows[name] = flat_metrics(np.concatenate(preds[name]), true)
        # regression variants return a soft-argmax (or Procrustes) pose, not a search argmax
        rows[name]["search_miss_rate"] = (float("nan") if not model.objective.ranks else
                                          float(np.mean(np.concatenate(misses[name]))))
    init_median = float(np.median(pose_errors(np.concatenate(inits), true)["loc_err_m"]))
    out_dir.mkdir(parents=True, exist_ok=True)
    _figure(rows, init_median, f"oracle swaps: {split}, {setting.name}", out_dir / FIGURE)
    return {
        "rows": rows,
        "figures": [FIGURE],
        "notes": (f"Setting {setting.name}, {len(true)} samples of '{split}': the model ('none') "
                  "and the same run with node depth, class embeddings (one-hot) or reliability "
                  "(0 static / -10 vehicle, void) replaced by ground truth, alone and together "
                  "('all'); node selection stays the model's. search_miss_rate: share of "
                  f"samples whose true pose outscores the search result. Initial pose median "
                  f"error {init_median:.2f} m."),
    }
