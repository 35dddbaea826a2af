"""CROSS (paper Sec. 3) in PyTorch: cross-view localization by hypothesis ranking.

Packages, bottom to top (docs/architecture.md has one line per module):

- `data/`         the typed `Batch`, the torch Dataset over a SPEC dataset, its cache, resizing,
                  the experiment-time derivations (noisy initial poses, the mono prior)
- `models/`       the model contract (`base.Localizer`), CROSS (`cross_model`), its networks
                  and math (nodes, alignment, matching, hypotheses, losses, search) and the
                  strategies its config picks (`objectives`: ranking or regression, matchers)
- `evaluation/`   evaluation settings, per-sample predictions, SPEC section 5 metrics
- `train/`        TrainConfig, the loop, DDP, checkpoints, run folders (`cross eval`)
- `analysis/`     semantics, structure, geometry and oracle analyses of a trained run
- `experiments/`  `cross experiment`, results, summaries, claims and reports

Camera and pose math lives in `simworld.geometry` only.
"""

from importlib import import_module

# Lazy exports: `import cross` stays cheap until a name is used.
_EXPORTS = {
    "CrossModel": "cross.models.cross_model",
    "HypothesisConfig": "cross.config", "LossConfig": "cross.config",
    "ModelConfig": "cross.config", "SearchConfig": "cross.config",
    "SearchResult": "cross.models.inference", "localize": "cross.models.inference",
    "search_c2f": "cross.models.inference", "search_exhaustive": "cross.models.inference",
    "training_loss": "cross.models.losses", "to_batch": "cross.data.pairs",
    "Batch": "cross.data.batch", "Localizer": "cross.models.base",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'cross' has no attribute {name!r}")
