"""CROSS: encoder + shared DPT decoder + structure / semantic heads + hypothesis scoring.

    model = CrossModel(ModelConfig(...))
    prep = model.prepare(batch)                 # features, nodes, back-projected points, target
    m, m_l = model.score(prep, poses)           # poses (B, K, 3) -> scores (B, K), (B, K, 4)
    logits = m * model.logit_scale()            # 1 / tau, learnable, init 1 / 0.07

Ground-to-ground: `model.reference_target(...)` gives a `GroundTarget` to score against.
Batch format: `cross.data.batch`. Losses: `cross.models.losses`. Search: `cross.models.inference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from simworld.geometry import GroundCamera

from cross.config import ModelConfig
from cross.data.batch import Batch, check_batch
from cross.models.alignment import GroundTarget, SatelliteTarget, backproject
from cross.models.base import Localizer
from cross.models.dpt import OUT_STRIDES, DPTDecoder
from cross.models.encoders import build_encoder
from cross.models.heads import SemanticHead, StructureHead, map_pixel_uv, ray_elevation_maps
from cross.models.nodes import Nodes, select_nodes
from cross.models.objectives import matcher_of, objective_of


@dataclass
class GroundMaps:
    """Per-scale ground outputs, lists over strides (1, 2, 4, 8)."""

    emb: list[torch.Tensor]     # (B, E, H/l, W/l)
    rel: list[torch.Tensor]     # (B, 1, H/l, W/l)
    depth: list[torch.Tensor]   # (B, 1, H/l, W/l) metres
    logvar: list[torch.Tensor]  # (B, 1, H/l, W/l)


@dataclass
class Prepared:
    """Everything hypothesis scoring needs, computed once per batch."""

    ground: GroundMaps
    nodes: Nodes
    points_cam: torch.Tensor    # (B, N, 3) nodes back-projected with their depth
    cam_z: torch.Tensor         # (B,)
    target: SatelliteTarget

    def pair(self, gi: torch.Tensor, tj: torch.Tensor) -> "Prepared":
        """Ground graphs of samples gi against targets of samples tj (both (P,) long)."""
        g = self.ground
        ground = GroundMaps(*([m[gi] for m in maps] for maps in (g.emb, g.rel, g.depth, g.logvar)))
        return Prepared(ground, self.nodes.index(gi), self.points_cam[gi], self.cam_z[gi],
                        self.target.index(tj))


OUTSIDE_DROP_LOGIT = -1.0e4   # exp(-1e4) = 0: an unseen node gets no softmax weight


class CrossModel(Localizer):
    """CROSS (paper Sec. 3) on the contract of cross/models/base.py."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.objective = objective_of(cfg)   # how it is trained and searched
        self.matcher = matcher_of(cfg)       # how a hypothesis is scored
        self.encoder = build_encoder(cfg)
        self.decoder = DPTDecoder(self.encoder.out_channels, cfg.feat_dim)
        self.structure = StructureHead(cfg.feat_dim, cfg.depth_bins, cfg.depth_min_m,
                                       cfg.depth_max_m, cfg.logvar_clamp, cfg.depth_ray_input,
                                       cfg.depth_init_m)
        self.semantic = SemanticHead(cfg.feat_dim, cfg.embed_dim, cfg.embed_zero_bias,
                                     cfg.embed_center)
        init = torch.tensor(math.log(1.0 / cfg.temperature_init))
        if cfg.learn_temperature:
            self.log_inv_tau = nn.Parameter(init)
        else:
            self.register_buffer("log_inv_tau", init)

    def logit_scale(self) -> torch.Tensor:
        """1 / tau (clamped at 100 as in CLIP so the learnable temperature stays sane)."""
        return self.log_inv_tau.clamp(max=math.log(100.0)).exp()

    def features(self, image: torch.Tensor) -> list[torch.Tensor]:
        """(B, 3, H, W) in [0, 1] -> [(B, C, H/l, W/l)] for l = 1, 2, 4, 8."""
        return self.decoder(self.encoder(image), image)

    def ground_maps(self, image: torch.Tensor, camera: GroundCamera | None = None) -> GroundMaps:
        """Per-scale ground outputs of images (B, 3, H, W); the (batched) camera matters only
        to a structure head that reads ray elevations (ModelConfig.depth_ray_input)."""
        feats = self.features(image)
        sem = [self.semantic(f) for f in feats]
        rays = [None] * len(feats)
        if self.cfg.depth_ray_input:
            H, W = image.shape[-2:]
            rays = ray_elevation_maps(camera, H, W, OUT_STRIDES, image.device, feats[0].dtype)
        struct = [self.structure(f, r) for f, r in zip(feats, rays)]
        return GroundMaps([s[0] for s in sem], [s[1] for s in sem], [s[0] for s in struct],
                          [s[1] for s in struct])

    def satellite_maps(self, image: torch.Tensor) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        sem = [self.semantic(f) for f in self.features(image)]
        return [s[0] for s in sem], [s[1] for s in sem]

    def nodes(self, ground: GroundMaps, camera: GroundCamera) -> Nodes:
        """The N nodes of ground maps of images `camera` (batched) took."""
        c = self.cfg
        H, W = camera.height, camera.width
        far = None
        if c.node_max_range_m is not None:   # horizontal range d cos(e) of each map pixel
            rays = ray_elevation_maps(camera, H, W, OUT_STRIDES, ground.depth[0].device,
                                      ground.depth[0].dtype)
            far = [(d.detach() * r[:, 1:2]) > c.node_max_range_m
                   for d, r in zip(ground.depth, rays)]
        blind = None
        if not camera.full_view:   # pixels outside the field of view never become nodes
            blind = [~camera.valid_at(map_pixel_uv(H, W, l, ground.depth[0].device)[None])[:, None]
                     for l in OUT_STRIDES]
        return select_nodes(ground.emb, ground.rel, ground.depth, (H, W), c.num_nodes,
                            c.nms_radius, c.node_border, camera.wraps, far, blind)

    def prepare(self, batch: Batch) -> Prepared:
        check_batch(batch)
        image = batch.ground
        camera = batch.ground_camera
        ground = self.ground_maps(image, camera)
        nodes = self.nodes(ground, camera)
        points = backproject(nodes.uv, nodes.depth, camera)
        sat_emb, sat_rel = self.satellite_maps(batch.sat)
        target = SatelliteTarget(sat_emb, sat_rel, batch.sat_center, batch.sat_mpp,
                                 batch.sat.shape[-1], self.outside_logit())
        return Prepared(ground, nodes, points, batch.cam_height, target)

    def reference_target(self, image: torch.Tensor, pose: torch.Tensor, cam_height: torch.Tensor,
                         camera: GroundCamera) -> GroundTarget:
        """A ground image with a known pose as the target (ground-to-ground transfer).

        image (B, 3, H, W) in [0, 1]; pose (B, 3) (x, y, yaw); cam_height (B,) world z;
        camera: the images' (batched) camera. Use it in place of `prep.target`:
        `score_hypotheses(prep.nodes, prep.points_cam, prep.cam_z, target, poses)`.
        """
        maps = self.ground_maps(image, camera)
        return GroundTarget(maps.emb, maps.rel, pose, cam_height, camera, self.outside_logit())

    def outside_logit(self) -> float | None:
        """Reliability logit of nodes the target cannot see (ModelConfig.outside_nodes)."""
        return OUTSIDE_DROP_LOGIT if self.cfg.outside_nodes == "drop" else None


