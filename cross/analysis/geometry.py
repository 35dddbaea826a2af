"""Transferable geometry (paper "Transferable Geometry", tab:kitti-geometry): zero-shot
ground-to-ground localization.

A model trained only for ground-to-satellite localization localizes a query frame with the
satellite tile replaced by an EARLIER ground frame of the same driving sequence: the reference
frame, at its true pose, becomes a `GroundTarget` (`CrossModel.reference_target`), and the same
hypothesis scoring and search (`cross.models.inference.localize` with the reference as target) around the
query's noisy initial pose give the query's world pose.

- `ground_pairs(data_root, split, gap)`: (query id, reference id) with reference index =
  query index - gap on the same sequence (meta.json "sequence"), both in `split`.
- `localize_ground_to_ground(model, query_batch, reference_batch, scfg, centre)`.
- `run(...)`: the shared analysis interface (cross/analysis/__init__.py). Rows
  "ground_to_satellite" (the query frames against their tiles, exactly as `cross eval`) and
  "ground_to_ground"; figure ground_to_ground.png.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from tqdm import tqdm

from simworld.dataset.layout import pose_of
from simworld.dataset.reader import read_dataset_json, read_meta, split_ids

from cross.config import SearchConfig
from cross.data.batch import Batch
from cross.data.loader import collate
from cross.evaluation.config import EvalSetting, search_config
from cross.evaluation.metrics import flat_metrics
from cross.evaluation.predict import eval_dataset, sync_device
from cross.models.alignment import GroundTarget, to_world
from cross.models.inference import SearchResult, localize
from cross.train.run_folder import load_run

ROWS = ("ground_to_satellite", "ground_to_ground")
FIGURE = "ground_to_ground.png"


# ---------------------------------------------------------------------------------------------
# pairs


def _sequence_index(metas: list[dict]) -> dict[tuple[str, int], str]:
    """(sequence id, frame index) -> sample id for the metas on a driving sequence."""
    out = {}
    for m in metas:
        seq = m.get("sequence")
        if seq is not None:
            out[(seq["id"], int(seq["index"]))] = m["sample_id"]
    return out


def pairs_of(metas: list[dict], gap: int = 1) -> list[tuple[str, str]]:
    """(query id, reference id) among `metas` (one split), in their order; see ground_pairs."""
    if gap < 1:
        raise ValueError(f"gap must be a positive number of frames, got {gap}")
    frames = _sequence_index(metas)
    pairs = []
    for m in metas:
        seq = m.get("sequence")
        if seq is None:
            continue
        ref = frames.get((seq["id"], int(seq["index"]) - gap))
        if ref is not None:
            pairs.append((m["sample_id"], ref))
    return pairs


def ground_pairs(data_root: str | Path, split: str, gap: int = 1) -> list[tuple[str, str]]:
    """Consecutive frames of the same driving sequence within `split`.

    Returns [(query id, reference id)] with reference index = query index - gap, ordered like
    the split's sample list (dataset.json). Samples without a "sequence" (not on a drive), and
    references outside the split, give no pair.
    """
    root = Path(data_root)
    ids = split_ids(read_dataset_json(root), split, root)
    return pairs_of([read_meta(root, sid) for sid in ids], gap)


# ---------------------------------------------------------------------------------------------
# localization


def reference_target(model, reference_batch: Batch) -> GroundTarget:
    """The reference frames (ground image, TRUE pose, camera height, camera) as scoring targets."""
    rb = reference_batch
    return model.reference_target(rb.ground, rb.pose_true, rb.cam_height,
                                  rb.ground_camera)


@torch.no_grad()
def localize_ground_to_ground(model, query_batch: Batch, reference_batch: Batch,
                              scfg: SearchConfig, centre: torch.Tensor,
                              prep=None) -> SearchResult:
    """Localize each query frame against its reference frame (batch-aligned, B each).

    query_batch: the model's batch format (`cross.data.batch`; its satellite is not scored);
    reference_batch: 'ground' (B, 3, H, W), 'pose_true' (B, 3), 'cam_height' (B,),
    'ground_camera'; centre (B, 3): the search centre (the query's noisy initial pose).
    `prep`: an already computed `model.prepare(query_batch)`.
    """
    q_model = query_batch.ground_camera.model
    r_model = reference_batch.ground_camera.model
    if type(query_batch.ground_camera) is not type(reference_batch.ground_camera):
        raise ValueError(f"query frames are {q_model} but reference frames are {r_model}; pair "
                         f"frames of one camera.")
    prep = model.prepare(query_batch) if prep is None else prep
    # the same inference as ground-to-satellite (`localize`: argmax search, or the regression
    # variants' soft-argmax), only the target differs
    prep = dataclasses.replace(prep, target=reference_target(model, reference_batch))
    return localize(model, query_batch, scfg, centre=centre, prep=prep)


@torch.no_grad()
def project_nodes(model, query_batch: Batch, reference_batch: Batch,
                  poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Query nodes (B, N, 2), their reference pixels (B, N, 2) with the query at `poses`
    (B, 3), and the visible mask (B, N) (the figure's correspondences)."""
    prep = model.prepare(query_batch)
    target = reference_target(model, reference_batch)
    uv, visible = target.project(to_world(prep.points_cam, poses[:, None], prep.cam_z))
    return prep.nodes.uv, uv[:, 0], visible[:, 0]


# ---------------------------------------------------------------------------------------------
# the analysis


def eval_setting(base: EvalSetting, translation_noise_m: float | None,
                 orientation_noise_deg: float | None) -> EvalSetting:
    """`base` with the given noise (validated like a config file's setting)."""
    over = {k: v for k, v in (("translation_noise_m", translation_noise_m),
                              ("orientation_noise_deg", orientation_noise_deg)) if v is not None}
    return EvalSetting.model_validate({**base.model_dump(), **over})


def _figure(path: Path, seq_xy: np.ndarray, seq_rows: dict[str, np.ndarray], seq_id: str,
            images: tuple[np.ndarray, np.ndarray], nodes: np.ndarray, proj: np.ndarray,
            visible: np.ndarray, pair: tuple[str, str]) -> None:
    matplotlib.use("Agg")

    fig = plt.figure(figsize=(12, 6))
    top = fig.add_subplot(1, 2, 1)
    top.plot(seq_xy[:, 0], seq_xy[:, 1], "k.-", lw=1, ms=4, label="true trajectory")
    for (name, xy), mk in zip(seq_rows.items(), ("s", "^")):
        top.scatter(xy[:, 0], xy[:, 1], marker=mk, s=30, facecolors="none",
                    edgecolors="C0" if mk == "s" else "C3", label=name.replace("_", " "))
    top.set_aspect("equal", adjustable="datalim")
    top.set(xlabel="x (m, east)", ylabel="y (m, north)", title=f"sequence {seq_id}")
    top.legend(fontsize=8)
    colours = plt.cm.hsv(np.linspace(0, 1, len(nodes), endpoint=False))
    for k, (img, title) in enumerate(zip(images, (f"query {pair[0]}: nodes",
                                                  f"reference {pair[1]}: projections"))):
        ax = fig.add_subplot(2, 2, 2 * (k + 1))
        ax.imshow(img)
        uv = nodes if k == 0 else proj[visible]
        c = colours if k == 0 else colours[visible]
        ax.scatter(uv[:, 0] - 0.5, uv[:, 1] - 0.5, s=12, c=c, edgecolors="k", linewidths=0.3)
        ax.set(xlim=(-0.5, img.shape[1] - 0.5), ylim=(img.shape[0] - 0.5, -0.5), title=title)
        ax.title.set_fontsize(9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _image(t: torch.Tensor) -> np.ndarray:
    return t.permute(1, 2, 0).clamp(0, 1).cpu().numpy()


def run(run_dir: Path, data_root: Path, split: str, *, out_dir: Path,
        max_samples: int | None = None, progress: bool = False, gap: int = 1,
        translation_noise_m: float | None = None,
        orientation_noise_deg: float | None = None) -> dict:
    """Ground-to-satellite vs zero-shot ground-to-ground localization of the same query frames.

    Noise and search: the run's first evaluation setting (noise overridable), initial poses
    from the evaluation's derivation (`eval_dataset`, cfg.eval.noise_seed); the first
    `max_samples` pairs of `ground_pairs(data_root, split, gap)`. Metrics per row: the SPEC
    section 5 keys flattened, n, and frame_distance_mean_m (query to reference, true poses).
    """
    run_dir, data_root, out_dir = Path(run_dir), Path(data_root), Path(out_dir)
    cfg, model, _, device = load_run(run_dir, "best")
    setting = eval_setting(cfg.eval.settings[0], translation_noise_m, orientation_noise_deg)
    scfg = search_config(cfg.eval.search, setting)
    ds = eval_dataset(cfg.data, cfg.eval, data_root, split, setting,
                      run_dir if cfg.data.cache else None)
    pairs = pairs_of(ds.metas, gap)
    if max_samples is not None:
        pairs = pairs[:max_samples]
    if not pairs:
        raise ValueError(f"{data_root}: split '{split}' has no two frames of one driving "
                         f"sequence {gap} frame(s) apart.")
    index = {sid: i for i, sid in enumerate(ds.ids)}
    preds = {r: [] for r in ROWS}
    secs = {r: 0.0 for r in ROWS}
    true, ref_true, fig_pair = [], [], None
    B = cfg.eval.batch_size
    chunks = range(0, len(pairs), B)
    if progress:
        chunks = tqdm(chunks, desc=f"ground-to-ground {split}", unit="batch", leave=False)
    model.eval()
    for b0 in chunks:
        chunk = pairs[b0:b0 + B]
        qb = collate([ds[index[q]] for q, _ in chunk]).to(device)
        rb = collate([ds[index[r]] for _, r in chunk]).to(device)
        with torch.no_grad():
            # one prepare for both rows; its time counts for each
            sync_device(device)
            t0 = time.perf_counter()
            prep = model.prepare(qb)
            sync_device(device)
            t_prep = time.perf_counter() - t0
            res = {}
            for row in ROWS:
                t0 = time.perf_counter()
                if row == "ground_to_satellite":
                    res[row] = localize(model, qb, scfg, prep=prep)
                else:
                    res[row] = localize_ground_to_ground(model, qb, rb, scfg, qb.pose_init,
                                                         prep=prep)
                sync_device(device)
                secs[row] += t_prep + time.perf_counter() - t0
                preds[row].append(res[row].pose.double().cpu().numpy())
        true.append(qb.pose_true.double().cpu().numpy())
        ref_true.append(rb.pose_true.double().cpu().numpy())
        if fig_pair is None:
            q1, r1 = qb.index(slice(0, 1)), rb.index(slice(0, 1))
            nodes, proj, vis = project_nodes(model, q1, r1,
                                             res["ground_to_ground"].pose[:1])
            fig_pair = (chunk[0], (_image(qb.ground[0]), _image(rb.ground[0])),
                        nodes[0].cpu().numpy(), proj[0].cpu().numpy(), vis[0].cpu().numpy())

    true, ref_true = np.concatenate(true), np.concatenate(ref_true)
    dist = float(np.mean(np.hypot(*(true[:, :2] - ref_true[:, :2]).T)))
    rows = {}
    for row in ROWS:
        rows[row] = flat_metrics(np.concatenate(preds[row]), true, secs[row])
        rows[row]["frame_distance_mean_m"] = dist

    # top view of the sequence with the most evaluated pairs
    seq_of = {m["sample_id"]: m.get("sequence", {}).get("id") for m in ds.metas}
    seqs = [seq_of[q] for q, _ in pairs]
    seq_id = max(dict.fromkeys(seqs), key=seqs.count)
    frames = sorted((m["sequence"]["index"], pose_of(m)[:2]) for m in ds.metas
                    if seq_of[m["sample_id"]] == seq_id)
    sel = np.array([s == seq_id for s in seqs])
    seq_rows = {row: np.concatenate(preds[row])[sel, :2] for row in ROWS}
    out_dir.mkdir(parents=True, exist_ok=True)
    pair, images, nodes, proj, vis = fig_pair
    _figure(out_dir / FIGURE, np.array([xy for _, xy in frames]), seq_rows, seq_id, images,
            nodes, proj, vis, pair)
    notes = (f"The same {len(pairs)} query frames of '{split}' localized against their "
             f"satellite tile (ground_to_satellite, as cross eval) and, zero-shot, against the "
             f"frame {gap} earlier on the same drive at its true pose (ground_to_ground, mean "
             f"{dist:.2f} m apart); setting {setting.name}, search {scfg.search}.")
    return {"rows": rows, "figures": [FIGURE], "notes": notes}
