"""Typed configuration of the CROSS model, its losses and its inference search.

All three are `simworld.config.StrictModel`s (pydantic, extra keys forbidden, frozen), so a
YAML section is validated once at the edge and the code below reads plain typed attributes.
Angles are given in degrees here (they come from files) and converted to radians by the
properties ending in `_rad`; everything inside the model is metres and radians.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, model_validator

from simworld.config import StrictModel

# Upper bounds of grid counts: far beyond any use (a 257^3 grid is 17M poses), so a typo is
# refused at load instead of exhausting memory later.
MAX_GRID = 257

Backbone = Literal["cnn", "dinov2_vits14", "dinov2_vitb14", "dinov2_vitl14", "efficientnet_lite0"]


class RankingConfig(StrictModel):
    """Hypothesis ranking: the paper's losses and search (cross/models/objectives.py Ranking)."""
    kind: Literal["ranking"] = "ranking"


class RegressionConfig(StrictModel):
    """Pose regression, the ablation without ranking (docs/ablations.md): `alignment` 3d keeps
    the 3D-grounded alignment (a soft-argmax over a hypothesis grid), 2d is the 2D-2D baseline
    (weighted Procrustes of 2D soft matches; needs point-wise matching)."""
    kind: Literal["regression"] = "regression"
    alignment: Literal["3d", "2d"] = "3d"


class StructureMatchingConfig(StrictModel):
    """Structure-aware matching: cosines at the aligned nodes, reliability softmax (the paper)."""
    kind: Literal["structure"] = "structure"


class PointwiseMatchingConfig(StrictModel):
    """Exclusive point-wise matching: log-probabilities over all satellite pixels (ablation)."""
    kind: Literal["pointwise"] = "pointwise"


ObjectiveConfig = Annotated[Union[RankingConfig, RegressionConfig], Field(discriminator="kind")]
MatchingConfig = Annotated[Union[StructureMatchingConfig, PointwiseMatchingConfig],
                           Field(discriminator="kind")]


def migrate_model_keys(model: dict) -> dict:
    """A stored run's `model` section (config.json, checkpoints) written before the tagged
    objective / matching configs: `regression: bool`, `alignment`, `matching: str` become
    `objective: {kind, alignment}` and `matching: {kind}`. Files users write use the new keys."""
    if "regression" not in model and "alignment" not in model \
            and not isinstance(model.get("matching"), str):
        return model
    m = dict(model)
    regression, alignment = m.pop("regression", False), m.pop("alignment", "3d")
    m["objective"] = {"kind": "regression", "alignment": alignment} if regression \
        else {"kind": "ranking"}
    if isinstance(m.get("matching"), str):
        m["matching"] = {"kind": m["matching"]}
    return m


class ModelConfig(StrictModel):
    """Architecture of CROSS (paper Sec. 3 and the implementation details)."""

    backbone: Backbone = "cnn"
    # Local path of a DINOv2 state dict with the official key names (e.g.
    # dinov2_vits14_pretrain.pth). Required for dinov2_*; nothing is ever downloaded.
    # efficientnet_lite0: optional (default: the state dict in the `pretrained` extra's wheel).
    weights: Optional[str] = None
    # Four ViT blocks fed to the DPT decoder (0-based). None: evenly spaced like DPT
    # (12 blocks: 2, 5, 8, 11; 24 blocks: 4, 11, 17, 23).
    vit_layers: Optional[tuple[int, int, int, int]] = None
    vit_fp16: bool = True                     # run the frozen ViT in fp16 on CUDA (as the authors)
    # efficientnet_lite0 only: ImageNet weights from the `pretrained` extra's wheel (or the
    # `weights` file); frozen, or fine-tuned with the rest (BatchNorm statistics stay frozen).
    freeze_backbone: bool = False
    cnn_width: int = Field(32, ge=4, le=1024)          # channels of the first stage of the cnn encoder
    feat_dim: int = Field(64, ge=4, le=4096)           # C, DPT output channels at every stride
    embed_dim: int = Field(8, ge=1, le=1024)           # semantic embedding size
    depth_bins: int = Field(64, ge=2, le=4096)         # D, uniform in log depth
    depth_min_m: float = Field(1.0, gt=0)
    depth_max_m: float = Field(100.0, gt=0)
    logvar_clamp: float = Field(10.0, gt=0)   # log-variance clamped to [-c, c]
    # The structure head also reads each pixel's ray elevation (sin, cos): the ground's depth
    # follows from it for a level camera at a known height (docs/recipe.md).
    depth_ray_input: bool = False
    # Initial depth: the depth logits' bias starts as a Gaussian in log depth around this value
    # (scale 0.5 in log depth), so training starts near a plausible metric scale; None: the
    # default initialisation (a near-uniform softmax, ~21 m over 1-100 m).
    depth_init_m: Optional[float] = Field(None, gt=0)
    # The semantic MLP's biases start at zero (PyTorch's default draws them): its embeddings
    # then share less of a common direction at init (mean cosine between satellite cells
    # 0.96 -> 0.64 on vigor-like), where a cosine's gradient is smallest (docs/recipe.md).
    embed_zero_bias: bool = False
    # Each semantic map (one image, one scale) has its spatial mean embedding subtracted, so
    # the cosine compares what differs between places, not a direction every pixel shares (a
    # named variant, not the paper; shipped in vigor-weak_2dof.yaml: docs/recipe.md, "Centred
    # embeddings").
    embed_center: bool = False
    num_nodes: int = Field(256, ge=4, le=65536)         # N over the 4 scales (N/4 per scale)
    nms_radius: Optional[int] = Field(None, ge=0)   # None: max(1, h // 64) of each map
    # Nodes whose predicted horizontal range exceeds this (sky, far facades: no tile can
    # confirm them) are picked only when nothing else is left. None: no range limit (paper).
    node_max_range_m: Optional[float] = Field(None, gt=0)
    node_border: Optional[int] = Field(None, ge=0)  # excluded border (map px); None: = radius
    # A node projected outside the target (tile / reference image): "zero" = cosine 0 with its
    # softmax weight kept (the authors' zero padding); "drop" = no weight (scored on the nodes
    # the target sees). Structure-aware matching only; point-wise matching floors its log P.
    outside_nodes: Literal["zero", "drop"] = "zero"
    temperature_init: float = Field(0.07, gt=0)
    learn_temperature: bool = True
    # How hypotheses are scored and how the model is trained and searched: tagged configs
    # (`kind`) naming the strategies of cross/models/objectives.py (docs/ablations.md).
    matching: MatchingConfig = StructureMatchingConfig()
    objective: ObjectiveConfig = RankingConfig()

    @model_validator(mode="after")
    def _check(self) -> "ModelConfig":
        if isinstance(self.objective, RegressionConfig) and self.objective.alignment == "2d" \
                and self.matching.kind != "pointwise":
            raise ValueError("objective alignment '2d' (the 2D-2D baseline) needs matching kind "
                             f"'pointwise', got {self.matching.kind!r}")
        if self.depth_max_m <= self.depth_min_m:
            raise ValueError("depth_max_m must be larger than depth_min_m")
        if self.depth_init_m is not None and not (
                self.depth_min_m <= self.depth_init_m <= self.depth_max_m):
            raise ValueError(f"depth_init_m {self.depth_init_m} must lie within depth_min_m "
                             f"{self.depth_min_m} and depth_max_m {self.depth_max_m}")
        if self.num_nodes % 4:
            raise ValueError("num_nodes must be a multiple of 4 (N/4 nodes per scale)")
        if self.backbone.startswith("dinov2") and not self.weights:
            raise ValueError(f"backbone {self.backbone} needs 'weights': a local DINOv2 "
                             "state-dict file (nothing is downloaded)")
        return self


class HypothesisConfig(StrictModel):
    """Pose hypotheses around a centre: a regular (x, y, yaw) grid or random perturbations."""

    mode: Literal["grid", "random"] = "grid"
    n_xy: int = Field(17, ge=1, le=MAX_GRID)       # grid steps per translation axis (odd keeps the centre)
    n_yaw: int = Field(17, ge=1, le=MAX_GRID)      # grid steps in yaw
    max_xy_m: float = Field(20.0, ge=0)
    max_yaw_deg: float = Field(180.0, ge=0, le=180)
    n_random: int = Field(4912, ge=1, le=1_000_000)  # negatives in `random` mode
    # Full supervision: n_local more negatives drawn uniformly within +-local_xy_m and
    # +-local_yaw_deg of the true pose, so the ranking also sees wrong poses close to the
    # truth (a 9-step grid over +-20 m has none closer than 5 m). 0: none (the paper). The
    # pose-regression ablations (model.objective kind regression) do not rank, so they ignore it.
    n_local: int = Field(0, ge=0, le=1_000_000)
    local_xy_m: float = Field(3.0, ge=0)
    local_yaw_deg: float = Field(15.0, ge=0, le=180)
    # ... and n_local_turns more around each quarter turn of the true pose (yaw + 90 / 180 /
    # 270 deg, the same box): the flips of symmetric streets and crossings, close to the truth's
    # position (docs/recipe.md, 2026-12-21). 0: none.
    n_local_turns: int = Field(0, ge=0, le=1_000_000)
    # Full supervision, grid mode: shift each sample's grid by a uniform draw within +-half a
    # step in x and y (`jitter_xy`) and in yaw (`jitter_yaw`), the cells at the truth's
    # translation (the truth and its turns in place) staying exact. A grid always centred on
    # the truth scores negatives only at fixed offsets (5 m apart for 9 steps over +-20 m), and
    # a score may peak between them at no cost to the loss (docs/recipe.md, 2026-12-21). Not
    # the paper (its grid is fixed). 2-DoF weak: `jitter_xy` shifts the translation grid around
    # the noisy translation (its yaw column is the label, so no `jitter_yaw`); measured, it
    # keeps that ranking at chance (docs/recipe.md), so it is a probe, not the recipe.
    jitter_xy: bool = False
    jitter_yaw: bool = False

    @property
    def max_yaw_rad(self) -> float:
        return math.radians(self.max_yaw_deg)


class LossConfig(StrictModel):
    """Training objective: hypothesis ranking (+ lambda * monocular guidance)."""

    supervision: Literal["full", "weak_2dof", "weak_3dof"] = "full"
    hypotheses: HypothesisConfig = HypothesisConfig()
    # The authors' code adds one ranking term per scale (weights softmaxed over the nodes of
    # that scale) to the combined term; the paper has only the combined term.
    per_scale_terms: bool = False
    # Authors' code, full supervision with per-scale terms: scale l's term scores its own grid
    # with the translation / yaw radius times sqrt(l) (yaw capped at 180 deg).
    per_scale_sqrt_radius: bool = False
    # The paper writes sums (over pixels, over the batch); `mean` averages instead so the
    # loss does not grow with the image size or the batch.
    reduction: Literal["mean", "sum"] = "mean"
    mono_weight: float = Field(0.1, ge=0)   # lambda
    # beta: also pull each image's log-scale shift mu towards the prior's (beta mu^2 per pixel).
    # The paper's L_mono is scale-invariant, which leaves the metric scale to the ranking alone;
    # with a prior that is metric up to a per-image error this anchors it. 0: the paper.
    mono_scale_weight: float = Field(0.0, ge=0)
    # False: node positions are detached in the ranking (or regression) term, so only the
    # monocular loss trains depth. `structure_warmup_steps` sets it False for the first N
    # training steps: early embeddings carry no signal, and the ranking's noise on node depth
    # (25x the monocular gradient) slows depth learning (docs/recipe.md). 0 / True: the paper.
    rank_trains_depth: bool = True
    structure_warmup_steps: int = Field(0, ge=0)
    # 2-DoF weak only: for the first N training steps the translation "grid" is the noisy
    # translation alone (n_xy 1), so the yaw columns are ranked at one position each. Not the
    # paper (its grid is fixed). A probe: the training seed whose max-pooled ranking stays at
    # chance (rank ln 9) stayed there with 200 warm-up steps too (docs/recipe.md, 2026-12-22),
    # so no shipped config uses it. 0: none.
    weak_xy_warmup_steps: int = Field(0, ge=0)
    # Weak supervision: how a yaw column's (2-DoF) or a pair's (3-DoF) scores are pooled over
    # the hypotheses of the unknown dimensions. 'max': the paper's max-pool (eqs. 16 / 17).
    # 'marginal': the likelihood summed over them, log sum exp(m / tau), the paper's
    # "marginalizing over the unknown horizontal translation" taken literally; the max is its
    # hard limit. Early in training the scores are noise and the max-pool hands all the
    # gradient to one noisy arg-max per column; the marginal spreads it by softmax share, so
    # what the columns differ in on average (the yaw) carries it (docs/recipe.md).
    weak_pool: Literal["max", "marginal"] = "max"
    # Weak supervision, grid hypotheses: the max-pool over a pair's hypotheses (3-DoF) or over
    # a yaw column's translations (2-DoF) is taken over a coarse-to-fine search whose coarse
    # level is the training grid: `weak_refine_levels` finer levels of 5 steps per axis, each
    # spanning +-1 step of the level before, around the `weak_refine_topk` best local maxima
    # (cross.models.inference.search_c2f, without gradient); the pose it finds is scored again
    # with gradient. That is the max of eqs. 16 / 17 over the search region rather than over
    # the grid's points only (a 7-step grid over +-20 m leaves the truth up to 3.3 m / 15 deg
    # from every hypothesis), with the gradient of a max-pool over every hypothesis searched.
    # Not in the paper. A probe: measured, it did not help 3-DoF weak (no localization at step
    # 500) nor the 2-DoF translation, and from step 0 the 2-DoF ranking never left chance
    # (docs/recipe.md, "The weak max-pool"), so no shipped config uses it. 0: the grid alone.
    weak_refine_levels: int = Field(0, ge=0, le=6)
    weak_refine_topk: int = Field(2, ge=1, le=64)
    # ... from this training step on (before it: the grid's own max-pool, which lets the 2-DoF
    # ranking start).
    weak_refine_from_step: int = Field(0, ge=0)
    # 3-DoF weak only: each ground image also ranks its own tile mirrored east-west (searched
    # around the mirrored noisy pose) as one more misaligned pair. It holds the same features
    # as the aligned tile, so a score that ignores the pose (a bag of features, which ranks
    # the batch's pairs as well as geometry does) cannot tell them apart (docs/recipe.md,
    # 2026-12-22). Not in the paper (its misaligned pairs are the batch's other tiles only). A
    # probe: measured, validation 13.6 m at best against 17-18 m, still the tile centre's level,
    # so no shipped config uses it.
    weak_mirror_negatives: bool = False
    # 2-DoF weak only: `weak_near_yaws` more negative yaw columns per sample, each at the true
    # yaw plus a draw uniform in +-[weak_near_yaw_deg[0], weak_near_yaw_deg[1]] deg and max-
    # pooled over the same translations. The grid's nearest negative yaw is 40 deg away (9
    # steps), which a score that is flat in translation beats at any roughly right position;
    # a yaw a few degrees off is beaten only where the nodes land within a metre or two
    # (docs/recipe.md). Uses only the yaw label, as the paper's 2-DoF setting allows (its K_ori
    # candidates are sampled). With `weak_refine_levels` each near column's translation is
    # searched as the grid's columns are, so a near yaw loses only where the score resolves a
    # rotation of a few degrees, i.e. places nodes within a metre. From `weak_near_from_step`
    # on (before: the grid alone, which lets the ranking start). 0: none.
    weak_near_yaws: int = Field(0, ge=0, le=64)
    weak_near_yaw_deg: tuple[float, float] = (5.0, 20.0)
    weak_near_from_step: int = Field(0, ge=0)
    # Weak supervision: each ground image also ranks its own tile at `weak_outside_negatives`
    # poses drawn uniformly over the tile outside the +-hypotheses.max_xy_m square around the
    # noisy translation (any yaw for 3-DoF, the true yaw for 2-DoF), max-pooled as one more
    # candidate beside the misaligned tiles (3-DoF) or the negative yaw columns (2-DoF). The
    # protocol's noise bound says the truth lies inside that square, so these are sure
    # negatives: the aligned tile's own features at the wrong place, which no score that
    # ignores the position (a bag of features, docs/recipe.md "The weak max-pool") tells from
    # the truth. Uses only the noisy pose and its bound, as the weak settings allow. Not in
    # the paper. Measured (docs/recipe.md, "Sure negatives outside the noise square"): 2-DoF
    # weak with 192 of them (shipped in vigor-weak_2dof.yaml) localizes on every seed; 3-DoF
    # weak with 588 still does not. From `weak_outside_from_step` on (before it: the paper's
    # ranking). 0: none.
    weak_outside_negatives: int = Field(0, ge=0, le=4096)
    weak_outside_from_step: int = Field(0, ge=0)
    # 3-DoF weak with a bounded yaw noise (data.orientation_noise_deg < 180: a compass-grade
    # noisy yaw, the reading of the paper's noisy initial pose in which it carries information):
    # each ground image also ranks its own tile at `weak_yaw_negatives` poses inside the
    # +-hypotheses.max_xy_m square but with a yaw outside the +-hypotheses.max_yaw_deg band
    # around the noisy yaw, max-pooled as one more candidate. The noise bound says the truth's
    # yaw lies inside the band, so these are sure negatives, the yaw's counterpart of
    # `weak_outside_negatives`: the right place at a wrong heading, which only a score that
    # depends on the heading tells from the truth. Uses only the noisy pose and its bound. Not
    # in the paper. Needs hypotheses.max_yaw_deg < 180 (and, in a training config, the data's
    # orientation noise within it). Measured once (docs/recipe.md, "3-DoF weak with a
    # compass-grade yaw"): with +-45 deg it does not start 3-DoF either; no shipped config uses
    # it. 0: none.
    weak_yaw_negatives: int = Field(0, ge=0, le=4096)
    # model.objective kind regression only: L1 pose loss |dx| + |dy| + w |dyaw| (w in metres per radian).
    regression_yaw_weight: float = Field(10.0, ge=0)
    # Full supervision only: a Gaussian soft target over the candidates instead of the paper's
    # one-hot truth, q_k ~ exp(-d_xy^2 / 2 sx^2 - d_yaw^2 / 2 syaw^2) (distances to the truth).
    # With one-hot targets and negatives within a metre, training can sharpen the score's basin
    # to a needle (~0.5 m) no search grid finds (docs/recipe.md); the soft target sets its width.
    # 0 / 0: the paper. Both or neither.
    soft_target_xy_m: float = Field(0.0, ge=0)
    soft_target_yaw_deg: float = Field(0.0, ge=0)
    chunk_size: int = Field(2048, ge=1, le=10_000_000)     # hypotheses scored at once
    checkpoint_chunks: bool = False         # recompute chunks in backward (bounded memory)

    @model_validator(mode="after")
    def _check_soft_target(self) -> "LossConfig":
        if (self.soft_target_xy_m > 0) != (self.soft_target_yaw_deg > 0):
            raise ValueError("soft_target_xy_m and soft_target_yaw_deg must both be > 0 (a soft "
                             f"target) or both 0 (one-hot), got {self.soft_target_xy_m} and "
                             f"{self.soft_target_yaw_deg}")
        if self.soft_target_xy_m > 0 and self.supervision != "full":
            raise ValueError("soft_target_xy_m / soft_target_yaw_deg need supervision 'full' (the "
                             f"target is centred on the true pose), got {self.supervision!r}")
        return self

    @model_validator(mode="after")
    def _check_hypotheses(self) -> "LossConfig":
        h, sup = self.hypotheses, self.supervision
        if (h.n_local or h.n_local_turns) and sup != "full":
            raise ValueError("loss.hypotheses.n_local / n_local_turns (negatives near the true "
                             f"pose) need loss.supervision 'full', got '{sup}'")
        # 2-DoF weak: the translation grid around the noisy translation may move (no label sits
        # on it); its yaw column is the label, so the yaw may not
        jitter_ok = h.mode == "grid" and (sup == "full" or (sup == "weak_2dof" and not h.jitter_yaw))
        if (h.jitter_xy or h.jitter_yaw) and not jitter_ok:
            raise ValueError("loss.hypotheses.jitter_xy / jitter_yaw (a jittered training grid) "
                             "need hypotheses mode 'grid' and loss.supervision 'full' (or "
                             "'weak_2dof' for jitter_xy alone), got "
                             f"'{sup}', '{h.mode}', jitter_yaw {h.jitter_yaw}")
        return self

    @model_validator(mode="after")
    def _check_weak_refine(self) -> "LossConfig":
        h = self.hypotheses
        if self.weak_refine_from_step > 0 and self.weak_refine_levels == 0:
            raise ValueError("weak_refine_from_step needs weak_refine_levels > 0")
        if self.weak_refine_levels > 0 and (self.supervision == "full" or h.mode != "grid"
                                            or h.jitter_xy):
            raise ValueError("weak_refine_levels needs supervision 'weak_2dof' or 'weak_3dof' "
                             "with grid hypotheses that do not jitter, got supervision "
                             f"{self.supervision!r}, hypotheses mode {h.mode!r}, "
                             f"jitter_xy {h.jitter_xy}")
        return self

    @model_validator(mode="after")
    def _check_weak_mirror(self) -> "LossConfig":
        if self.weak_mirror_negatives and self.supervision != "weak_3dof":
            raise ValueError("weak_mirror_negatives needs supervision 'weak_3dof', got "
                             f"{self.supervision!r}")
        return self

    @model_validator(mode="after")
    def _check_weak_outside(self) -> "LossConfig":
        if self.weak_outside_negatives and self.supervision == "full":
            raise ValueError("weak_outside_negatives needs supervision 'weak_2dof' or "
                             "'weak_3dof' (full supervision has the true pose's own negatives)")
        if self.weak_outside_from_step and not self.weak_outside_negatives:
            raise ValueError("weak_outside_from_step needs weak_outside_negatives > 0")
        return self

    @model_validator(mode="after")
    def _check_weak_yaw(self) -> "LossConfig":
        if self.weak_yaw_negatives and (self.supervision != "weak_3dof"
                                        or self.hypotheses.max_yaw_deg >= 180.0):
            raise ValueError("weak_yaw_negatives needs supervision 'weak_3dof' and "
                             "hypotheses.max_yaw_deg < 180 (the band the noisy yaw's bound "
                             f"allows), got supervision {self.supervision!r}, max_yaw_deg "
                             f"{self.hypotheses.max_yaw_deg}")
        return self

    @model_validator(mode="after")
    def _check_weak_pool(self) -> "LossConfig":
        if self.weak_pool != "max" and self.supervision == "full":
            raise ValueError(f"weak_pool {self.weak_pool!r} needs supervision 'weak_2dof' or "
                             "'weak_3dof' (full supervision ranks every hypothesis, nothing is "
                             "pooled)")
        return self

    @model_validator(mode="after")
    def _check_weak_xy_warmup(self) -> "LossConfig":
        if self.weak_xy_warmup_steps > 0 and (self.supervision != "weak_2dof"
                                              or self.hypotheses.mode != "grid"):
            raise ValueError("weak_xy_warmup_steps needs supervision 'weak_2dof' with grid "
                             f"hypotheses, got supervision {self.supervision!r}, hypotheses "
                             f"mode {self.hypotheses.mode!r}")
        return self

    @model_validator(mode="after")
    def _check_weak_near_yaws(self) -> "LossConfig":
        lo, hi = self.weak_near_yaw_deg
        if not 0 < lo <= hi <= 180:
            raise ValueError(f"weak_near_yaw_deg must be (lo, hi) with 0 < lo <= hi <= 180 deg, "
                             f"got {self.weak_near_yaw_deg}")
        if self.weak_near_yaws and (self.supervision != "weak_2dof" or self.hypotheses.mode != "grid"):
            raise ValueError("weak_near_yaws needs supervision 'weak_2dof' with grid hypotheses, "
                             f"got supervision {self.supervision!r}, hypotheses mode "
                             f"{self.hypotheses.mode!r}")
        if self.weak_near_from_step and not self.weak_near_yaws:
            raise ValueError("weak_near_from_step needs weak_near_yaws > 0")
        return self

    @property
    def soft_target(self) -> bool:
        return self.soft_target_xy_m > 0

    def at_step(self, step: int) -> "LossConfig":
        """The objective of training step `step` (0-based): within the structure warm-up the
        ranking does not train depth; within the weak translation warm-up the 2-DoF ranking
        scores the noisy translation alone; before `weak_refine_from_step` the weak max-pool
        is the grid's own, before `weak_near_from_step` there are no near yaw columns, before
        `weak_outside_from_step` no negatives outside the noise square."""
        cfg = self
        if step < self.structure_warmup_steps and self.rank_trains_depth:
            cfg = cfg.model_copy(update={"rank_trains_depth": False})
        if step < self.weak_refine_from_step:
            cfg = cfg.model_copy(update={"weak_refine_levels": 0})
        if step < self.weak_near_from_step:
            cfg = cfg.model_copy(update={"weak_near_yaws": 0, "weak_near_from_step": 0})
        if step < self.weak_outside_from_step:
            cfg = cfg.model_copy(update={"weak_outside_negatives": 0, "weak_outside_from_step": 0})
        if step < self.weak_xy_warmup_steps and self.hypotheses.n_xy > 1:
            cfg = cfg.model_copy(update={"hypotheses": cfg.hypotheses.model_copy(
                update={"n_xy": 1, "jitter_xy": False})})
        return cfg


class SearchConfig(StrictModel):
    """Inference: exhaustive grid argmax or coarse-to-fine search around the initial pose."""

    search: Literal["exhaustive", "c2f"] = "exhaustive"
    n_xy: int = Field(33, ge=1, le=MAX_GRID)
    n_yaw: int = Field(129, ge=1, le=MAX_GRID)
    max_xy_m: float = Field(20.0, ge=0)
    max_yaw_deg: float = Field(180.0, ge=0, le=180)
    # c2f: a coarse grid of (c2f_coarse_xy, c2f_coarse_yaw) over the full range, then
    # `c2f_levels` finer grids of (c2f_fine_xy, c2f_fine_yaw) spanning +-1 previous step around
    # each of the `c2f_topk` best hypotheses of the level before.
    c2f_coarse_xy: int = Field(9, ge=1, le=MAX_GRID)
    c2f_coarse_yaw: int = Field(33, ge=1, le=MAX_GRID)
    c2f_fine_xy: int = Field(5, ge=1, le=MAX_GRID)
    c2f_fine_yaw: int = Field(5, ge=1, le=MAX_GRID)
    c2f_levels: int = Field(3, ge=0, le=12)   # 3: c2f ends finer than the 33-step exhaustive grid
    c2f_topk: int = Field(3, ge=1, le=1024)
    # Seed the first refinement with the topk best local maxima of the coarse score map (one
    # seed per basin) rather than the topk best coarse cells.
    c2f_peaks: bool = False
    # Keep the finer levels inside the +-max_xy_m, +-max_yaw_deg box (the prior's region);
    # false: the search before 2026-12-24, whose levels could step past the box's border.
    c2f_clamp: bool = True
    chunk_size: int = Field(4096, ge=1, le=10_000_000)

    @property
    def max_yaw_rad(self) -> float:
        return math.radians(self.max_yaw_deg)
