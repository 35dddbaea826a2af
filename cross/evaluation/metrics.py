"""SPEC section 5 metrics, computed from predicted and true poses (or a predictions file).

Localization error: Euclidean (x, y) distance, metres. Orientation error:
`simworld.geometry.angle_error_deg` (floor modulo, in [0, 180]). Recall at t: fraction of
samples with error STRICTLY below t. Lateral / longitudinal: medians of the absolute
components of the position error along the true heading (`lateral_longitudinal`).
fps: samples per second of inference time (model + search, no data loading).
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path

import numpy as np

from simworld.geometry import angle_error_deg, lateral_longitudinal

LOC_THRESHOLDS_M = (1, 3, 5)
ORI_THRESHOLDS_DEG = (1, 3, 5)
METRIC_KEYS = ("n", "loc_mean_m", "loc_median_m", "ori_mean_deg", "ori_median_deg",
               "loc_recall", "ori_recall", "lateral_median_m", "longitudinal_median_m", "fps")
SETTING_KEYS = ("orientation_noise_deg", "translation_noise_m", "search")


def pose_errors(pred: np.ndarray, true: np.ndarray) -> dict[str, np.ndarray]:
    """pred, true (n, 3) (x, y, yaw radians) -> per-sample errors (n,) each."""
    pred, true = np.asarray(pred, np.float64), np.asarray(true, np.float64)
    loc = np.hypot(pred[:, 0] - true[:, 0], pred[:, 1] - true[:, 1])
    ori = angle_error_deg(np.degrees(pred[:, 2]), np.degrees(true[:, 2]))
    lat, lon = lateral_longitudinal(pred[:, :2], true[:, :2], true[:, 2])
    return {"loc_err_m": loc, "ori_err_deg": ori, "lateral_m": lat, "longitudinal_m": lon}


def recall(err: np.ndarray, thresholds) -> dict[str, float]:
    return {str(t): float(np.mean(err < t)) for t in thresholds}


def localization_metrics(pred: np.ndarray, true: np.ndarray,
                         infer_seconds: float | None) -> dict:
    """Every SPEC section 5 key for n samples; fps = n / infer_seconds (None if unknown)."""
    if len(pred) == 0:
        raise ValueError("no predictions to compute metrics from")
    e = pose_errors(pred, true)
    n = len(pred)
    fps = (n / infer_seconds) if infer_seconds and infer_seconds > 0 else None
    return {
        "n": n,
        "loc_mean_m": float(np.mean(e["loc_err_m"])),
        "loc_median_m": float(np.median(e["loc_err_m"])),
        "ori_mean_deg": float(np.mean(e["ori_err_deg"])),
        "ori_median_deg": float(np.median(e["ori_err_deg"])),
        "loc_recall": recall(e["loc_err_m"], LOC_THRESHOLDS_M),
        "ori_recall": recall(e["ori_err_deg"], ORI_THRESHOLDS_DEG),
        "lateral_median_m": float(np.median(np.abs(e["lateral_m"]))),
        "longitudinal_median_m": float(np.median(np.abs(e["longitudinal_m"]))),
        "fps": fps,
    }


def flat_metrics(pred: np.ndarray, true: np.ndarray,
                 infer_seconds: float | None = None) -> dict[str, float]:
    """`localization_metrics` flattened to floats for tables (loc_recall_1, ...); fps only when
    `infer_seconds` is given."""
    out = {}
    for k, v in localization_metrics(pred, true, infer_seconds).items():
        if isinstance(v, dict):
            out.update({f"{k}_{t}": float(x) for t, x in v.items()})
        elif v is not None:
            out[k] = float(v)
    return out


def read_predictions(path: str | Path) -> list[dict]:
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def _pose(d: dict) -> list[float]:
    return [d["x"], d["y"], d["yaw_rad"]]


def metrics_by_setting(records: list[dict]) -> "OrderedDict[str, dict]":
    """Group prediction records by setting (file order) -> {setting name: metrics + setting}.

    Errors are recomputed from each record's pred / true poses (never read from the file);
    fps from the records' `infer_s` (seconds of inference per sample).
    """
    groups: OrderedDict[str, list[dict]] = OrderedDict()
    for r in records:
        groups.setdefault(r["setting"], []).append(r)
    out: OrderedDict[str, dict] = OrderedDict()
    for name, rs in groups.items():
        pred = np.array([_pose(r["pred"]) for r in rs])
        true = np.array([_pose(r["true"]) for r in rs])
        secs = sum(float(r.get("infer_s") or 0.0) for r in rs)
        m = {k: rs[0][k] for k in SETTING_KEYS}
        m.update(localization_metrics(pred, true, secs))
        out[name] = m
    return out


def initial_errors(records: list[dict]) -> dict[str, float]:
    """Median localization / orientation error of the initial poses (the 'no method' baseline)
    and, where records carry the tile centre, `centre_loc_median_m`: the error of always
    answering the satellite tile's centre. It measures the location prior a dataset's tile
    placement offers (KITTI's satmaps are centred on the GPS): a model may learn it instead of
    matching, so compare loc_median_m with it, not only with the initial pose."""
    init = np.array([_pose(r["init"]) for r in records])
    true = np.array([_pose(r["true"]) for r in records])
    e = pose_errors(init, true)
    out = {"init_loc_median_m": float(np.median(e["loc_err_m"])),
           "init_ori_median_deg": float(np.median(e["ori_err_deg"]))}
    if all("sat_center" in r for r in records):
        c = np.array([[r["sat_center"]["x"], r["sat_center"]["y"]] for r in records])
        out["centre_loc_median_m"] = float(np.median(np.hypot(*(true[:, :2] - c).T)))
    return out


def metrics_file(records: list[dict], split: str, extra: dict | None = None) -> dict:
    """The metrics-SPLIT.json document: the first setting's keys at the top, and by_setting."""
    by = metrics_by_setting(records)
    if not by:
        raise ValueError("no predictions to compute metrics from")
    settings = []
    for name, m in by.items():
        rs = [r for r in records if r["setting"] == name]
        settings.append(dict(m, setting=name, **initial_errors(rs)))
    top = {k: v for k, v in settings[0].items()}
    doc = dict(split=split, **top)
    doc.update(extra or {})
    doc["by_setting"] = settings
    return doc
