"""The analyses `cross analyze` and experiments can run: name -> module, imported only when run.

Every module `cross/analysis/<name>.py` exposes (the shared interface)

    run(run_dir, data_root, split, *, out_dir, max_samples=None, progress=False) -> dict

returning {"rows": {row: {metric: float}}, "figures": [file names in out_dir], "notes": str}.
`analyze` runs one and saves OUT/<name>-<split>.json (the returned document plus "analysis",
"analysis_version" (`VERSIONS`), "split", "max_samples", "checkpoint_step", "eval" (the
checkpoint's evaluation settings), "dataset_fingerprint" and "time_s") with its figures in
OUT/<name>-<split>/; with `skip_existing` a saved document of the same inputs is reused
instead (experiments resume this way; a changed checkpoint, evaluation setting, dataset or
analysis version redoes it).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import time
from pathlib import Path

from simworld.config import ConfigError
from simworld.dataset.io import atomic_write_text
from simworld.dataset.reader import read_dataset_json

from cross.models.inference import SEARCH_VERSION
from cross.train import checkpoint as ckpt
from cross.train.config import config_from_json

ANALYSES: dict[str, str] = {
    "semantics": "cross.analysis.semantics",   # cross-view segmentation / prototype consistency
    "depth": "cross.analysis.depth",           # metric depth of the structure head vs the prior
    "geometry": "cross.analysis.geometry",     # ground-to-satellite vs zero-shot ground-to-ground
    "oracle": "cross.analysis.oracle",         # components replaced by their ground truth
}

# Raised when an analysis's document changes what it holds, so a saved document of another
# version is redone, not reused (documents saved before versions were recorded are version 1).
VERSIONS: dict[str, int] = {
    "depth": 2,   # 2: the row mono_prior_metric (the prior at its own scale)
}


def known() -> list[str]:
    return list(ANALYSES)


def check_names(names, source: str) -> None:
    """ConfigError naming `source` unless every name is a known analysis (nothing imported)."""
    for n in names:
        if n not in ANALYSES:
            raise ConfigError(f"{source}: unknown analysis '{n}', expected one of "
                              f"{', '.join(known())}.")


def available(name: str) -> bool:
    """True when the analysis module is installed (found without importing it)."""
    check_names([name], "analysis")
    return importlib.util.find_spec(ANALYSES[name]) is not None


def load(name: str):
    """The `run` function of analysis `name` (its module imported now)."""
    check_names([name], "analysis")
    if not available(name):
        raise ConfigError(f"analysis '{name}' is not available: module {ANALYSES[name]} "
                          f"is missing.")
    return importlib.import_module(ANALYSES[name]).run


def doc_path(out_dir: Path, name: str, split: str) -> Path:
    return Path(out_dir) / f"{name}-{split}.json"


def figure_dir(out_dir: Path, name: str, split: str) -> Path:
    return Path(out_dir) / f"{name}-{split}"


def check_result(doc, name: str) -> dict:
    """The analysis result in its documented shape (ValueError naming what is wrong)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), dict):
        raise ValueError(f"analysis '{name}' returned no 'rows' mapping")
    rows = {}
    for row, metrics in doc["rows"].items():
        if not isinstance(metrics, dict):
            raise ValueError(f"analysis '{name}' row '{row}' is not a mapping of metrics")
        rows[str(row)] = {}
        for k, v in metrics.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"analysis '{name}' row '{row}' metric '{k}' is not a number")
            # JSON has no NaN: a metric without data is stored as null
            rows[str(row)][str(k)] = float(v) if math.isfinite(float(v)) else None
    figures = [str(f) for f in doc.get("figures", [])]
    return {"rows": rows, "figures": figures, "notes": str(doc.get("notes", ""))}


def _inputs(run_dir: Path, data_root: Path) -> dict:
    """What an analysis document depends on besides its name, split and max_samples: the
    checkpoint (its step and evaluation settings, which pick the searched poses), the search
    code's version and the dataset. A saved document is reused only if they all still hold."""
    out: dict = {"checkpoint_step": None, "eval": None, "search_version": SEARCH_VERSION,
                 "dataset_fingerprint": read_dataset_json(data_root).get("fingerprint")}
    for name in (ckpt.BEST, ckpt.LATEST):
        p = Path(run_dir) / name
        if p.is_file():
            state = ckpt.load(p)
            cfg = config_from_json(state["config"], str(p))
            out["checkpoint_step"] = int(state["step"])
            out["eval"] = cfg.eval.model_dump(mode="json",
                                              include={"settings", "search", "noise_seed"})
            break
    return out


def analyze(name: str, run_dir: str | Path, data_root: str | Path, split: str,
            out_dir: str | Path, *, max_samples: int | None = None, progress: bool = False,
            skip_existing: bool = False) -> dict:
    """Run analysis `name` on one run and split; returns (and saves) its document."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    path = doc_path(out_dir, name, split)
    inputs = _inputs(run_dir, Path(data_root))
    version = VERSIONS.get(name, 1)
    if skip_existing and path.is_file():
        old = json.loads(path.read_text())
        # documents saved before a key was recorded are taken to match on it
        if old.get("max_samples") == max_samples and \
                old.get("analysis_version", 1) == version and \
                all(old.get(k, v) == v for k, v in inputs.items()):
            return old
    fn = load(name)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = check_result(fn(run_dir, Path(data_root), split, out_dir=figure_dir(out_dir, name, split),
                          max_samples=max_samples, progress=progress), name)
    doc = {"analysis": name, "analysis_version": version, "split": split,
           "max_samples": max_samples, **inputs, **res,
           "time_s": time.perf_counter() - t0}
    atomic_write_text(path, json.dumps(doc, indent=2))
    return doc
