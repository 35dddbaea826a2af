"""CROSS (paper Sec. 3) in PyTorch: cross-view localization by hypothesis ranking.

One file per concern (tensor shapes in each docstring):

- `config`     ModelConfig, LossConfig (+ HypothesisConfig), SearchConfig (StrictModels)
- `batch`      the batch dict the dataset loader provides, and `check_batch`
- `models/`    encoders (cnn | frozen in-repo DINOv2), dpt (shared decoder, strides 1-8),
               heads (structure, semantic), cross_model (CrossModel)
- `nodes`      NMS + top-N/4 ground nodes per scale
- `alignment`  back-projection, pose hypotheses, satellite / ground projection, sampling
- `matching`   structure-aware score m and chunked hypothesis scoring
- `hypotheses` grids and random perturbations of (x, y, yaw)
- `losses`     ranking losses (full, 2-DoF weak, 3-DoF weak) and the monocular-guided loss
- `inference`  exhaustive and coarse-to-fine search

Camera and pose math lives in `simworld.geometry` only.
"""

from importlib import import_module

# Lazy exports: `import cross` stays cheap until a name is used.
_EXPORTS = {
    "CrossModel": "cross.models.cross_model",
    "HypothesisConfig": "cross.models.config", "LossConfig": "cross.models.config",
    "ModelConfig": "cross.models.config", "SearchConfig": "cross.models.config",
    "SearchResult": "cross.models.inference", "localize": "cross.models.inference",
    "search_c2f": "cross.models.inference", "search_exhaustive": "cross.models.inference",
    "training_loss": "cross.models.losses", "to_batch": "cross.data.pairs",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'cross' has no attribute {name!r}")
