"""Per-pair stride-1 features of a run on a split, for the semantics and depth analyses.

A *source* maps a batch to one `SourceOutput` per pair: the ground and satellite semantic
feature maps (`ViewFeatures`), the reliability logits and the predicted ground depth where the
source has them. Sources:

- `model_source(model)`: CROSS's stride-1 maps (index 0 of `model.ground_maps` /
  `model.satellite_maps`): embeddings (E, H, W), reliability logits (H, W), and metric depth
  (H, W) - z-depth for pinhole, range for equirect, as `cross.models.alignment.backproject` reads
  it, i.e. the convention of the dataset's `ground_depth`.
- `backbone_source(encoder)`: the frozen encoder's last feature map (DINOv2: the normed
  output of the last ViT block on the patch grid; EfficientNet-Lite0: block 10, stride 16),
  kept at its own resolution and bilinearly upsampled to the image on demand
  (`ViewFeatures.rows` / `.sample`), so no (D, H, W) map of a large ViT is ever held whole.

`run_sources(run_dir)` gives the analyses' three: "trained" (the best checkpoint),
"untrained" (the same architecture from `torch.manual_seed(cfg.seed)`, i.e. the weights
training started from: `build_model` seeds the same way) and, for a non-"cnn" backbone,
"backbone" (the untrained model's encoder: pretrained, never fine-tuned). `iter_pairs` walks a
split in order and yields `PairFeatures` (labels, depth, RGB as numpy; maps as torch tensors on
the run's device).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from simworld.geometry import GroundCamera

from cross.data.batch import Batch
from cross.data.datasets import cache_path, make_dataset
from cross.data.loader import collate
from cross.models.cross_model import CrossModel
from cross.models.encoders import DinoV2Encoder, EfficientNetLite0Encoder
from cross.train.config import TrainConfig
from cross.train.run_folder import build_model, load_run

FEATURE_KEYS = ("ground", "ground_camera", "sat", "ground_depth", "ground_semantic", "ground_instance",
                "sat_semantic")
CHUNK_FLOATS = 1 << 24  # stride-1 rows resampled at once: <= 64 MB of float32


@dataclass
class ViewFeatures:
    """One view's semantic features; pixel (i, j) of `emb` covers image pixels
    [sy i, sy (i + 1)) x [sx j, sx (j + 1)) (stride (1, 1): the map is at image resolution)."""

    emb: torch.Tensor                   # (D, h, w)
    size: tuple[int, int]               # (H, W) of the image
    stride: tuple[float, float] = (1.0, 1.0)
    rel: torch.Tensor | None = None     # (H, W) reliability logits at stride 1

    @property
    def native(self) -> bool:
        return tuple(self.emb.shape[-2:]) == tuple(self.size) and self.stride == (1.0, 1.0)

    def _resample(self, v: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Bilinear features at pixel centres (v + 0.5, u + 0.5), v, u (...,) -> (D, ...).

        grid_sample(align_corners=False, border) at map coordinates centre / stride: for an
        exact stride (map covering the image) this is F.interpolate(bilinear,
        align_corners=False) to (H, W), computed only where asked."""
        D, h, w = self.emb.shape
        sy, sx = self.stride
        gx = 2.0 * ((u.to(self.emb.dtype) + 0.5) / sx) / w - 1.0
        gy = 2.0 * ((v.to(self.emb.dtype) + 0.5) / sy) / h - 1.0
        grid = torch.stack([gx, gy], -1).reshape(1, 1, -1, 2)
        out = F.grid_sample(self.emb[None], grid, mode="bilinear", padding_mode="border",
                            align_corners=False)
        return out[0, :, 0].reshape((D,) + tuple(v.shape))

    def rows(self, max_floats: int = CHUNK_FLOATS) -> Iterator[tuple[int, torch.Tensor]]:
        """Stride-1 features in row blocks: (first row r0, (D, r, W)), top to bottom."""
        H, W = self.size
        D = self.emb.shape[0]
        step = max(1, max_floats // max(1, D * W))
        for r0 in range(0, H, step):
            r1 = min(H, r0 + step)
            if self.native:
                yield r0, self.emb[:, r0:r1]
            else:
                dev = self.emb.device
                v, u = torch.meshgrid(torch.arange(r0, r1, device=dev),
                                      torch.arange(W, device=dev), indexing="ij")
                yield r0, self._resample(v, u)

    def sample(self, flat: np.ndarray) -> np.ndarray:
        """Stride-1 features at flat pixel indices (n,) (row-major over (H, W)) -> (n, D)
        float32."""
        W = self.size[1]
        idx = torch.as_tensor(np.asarray(flat, np.int64), device=self.emb.device)
        v, u = idx // W, idx % W
        if self.native:
            f = self.emb[:, v, u]
        else:
            f = self._resample(v, u)
        return f.T.float().cpu().numpy()

    def full(self) -> np.ndarray:
        """All stride-1 features (D, H, W) float32 (for small maps: tests, figures)."""
        return torch.cat([c for _, c in self.rows()], dim=1).float().cpu().numpy()


@dataclass
class SourceOutput:
    ground: ViewFeatures
    sat: ViewFeatures
    depth: np.ndarray | None = None   # (H, W) predicted ground depth, metres (see module doc)


Source = Callable[[dict], list[SourceOutput]]


@dataclass
class PairFeatures:
    """One ground-satellite pair: ground truth as numpy, features per source."""

    index: int                        # position in the split
    sample_id: str
    ground_camera: GroundCamera       # this pair's (batch of one)
    ground_rgb: np.ndarray            # (Hg, Wg, 3) float32 in [0, 1]
    sat_rgb: np.ndarray               # (S, S, 3) float32 in [0, 1]
    ground_semantic: np.ndarray       # (Hg, Wg) uint8 class ids
    sat_semantic: np.ndarray          # (S, S) uint8
    ground_depth: np.ndarray          # (Hg, Wg) float32, the camera's depth_kind, 0 = none
    ground_instance: np.ndarray       # (Hg, Wg) int32
    sources: dict[str, SourceOutput] = field(default_factory=dict)


def model_source(model: CrossModel) -> Source:
    """CROSS's stride-1 embeddings, reliability logits and depth for each pair of a batch."""

    @torch.no_grad()
    def fn(batch: Batch) -> list[SourceOutput]:
        g = model.ground_maps(batch.ground, batch.ground_camera)
        s_emb, s_rel = model.satellite_maps(batch.sat)
        Hg, Wg = batch.ground.shape[-2:]
        S = batch.sat.shape[-1]
        depth = g.depth[0][:, 0].float().cpu().numpy()
        return [SourceOutput(ViewFeatures(g.emb[0][i].float().clone(), (Hg, Wg),
                                          rel=g.rel[0][i, 0].float().clone()),
                             ViewFeatures(s_emb[0][i].float().clone(), (S, S),
                                          rel=s_rel[0][i, 0].float().clone()),
                             depth[i])
                for i in range(batch.ground.shape[0])]

    return fn


@torch.no_grad()
def backbone_map(encoder: torch.nn.Module,
                 image: torch.Tensor) -> tuple[torch.Tensor, tuple[float, float]]:
    """The frozen encoder's last feature map of images (B, 3, H, W) in [0, 1].

    Returns (B, D, h, w) float32 and its stride (sy, sx) in image pixels. DINOv2: the image is
    resized to multiples of 14 as `DinoV2Encoder.forward` does (the patch grid covers the image
    exactly: stride H / h); EfficientNet-Lite0: the stride-16 map of block 10.
    """
    H, W = image.shape[-2:]
    if isinstance(encoder, DinoV2Encoder):
        (f,) = encoder.vit_maps(image, [len(encoder.vit.blocks) - 1])
        f = f.float()
        return f, (H / f.shape[-2], W / f.shape[-1])
    if isinstance(encoder, EfficientNetLite0Encoder):
        return encoder(image)[-1].float(), (16.0, 16.0)
    raise ValueError(f"backbone features: encoder {type(encoder).__name__} is not a frozen "
                     "pretrained backbone (DinoV2Encoder or EfficientNetLite0Encoder).")


def backbone_source(encoder: torch.nn.Module) -> Source:
    """The frozen encoder's last map of both views, upsampled lazily (no reliability, depth)."""

    def fn(batch: Batch) -> list[SourceOutput]:
        g, g_stride = backbone_map(encoder, batch.ground)
        s, s_stride = backbone_map(encoder, batch.sat)
        Hg, Wg = batch.ground.shape[-2:]
        S = batch.sat.shape[-1]
        return [SourceOutput(ViewFeatures(g[i].clone(), (Hg, Wg), g_stride),
                             ViewFeatures(s[i].clone(), (S, S), s_stride))
                for i in range(g.shape[0])]

    return fn


def untrained_model(cfg: TrainConfig, device: torch.device) -> CrossModel:
    """The run's architecture from torch.manual_seed(cfg.seed): the weights before training."""
    return build_model(cfg, device).eval()


def run_sources(run_dir: Path, *, with_backbone: bool = True, with_untrained: bool = True,
                device: str | None = None) -> tuple[TrainConfig, torch.device, dict[str, Source]]:
    """(config, device, {"trained", "untrained"[, "backbone"]: source}) of a run folder.

    "backbone" only when cfg.model.backbone is not "cnn" (a from-scratch CNN has no
    foundation-model features)."""
    cfg, model, _, dev = load_run(Path(run_dir), "best", device)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    sources = {"trained": model_source(model)}
    if with_untrained or with_backbone:
        fresh = untrained_model(cfg, dev)
        if with_untrained:
            sources["untrained"] = model_source(fresh)
        if with_backbone and cfg.model.backbone != "cnn":
            sources["backbone"] = backbone_source(fresh.encoder)
    return cfg, dev, sources


def split_dataset(cfg: TrainConfig, data_root: Path, split: str, run_dir: Path | None,
                  max_samples: int | None = None):
    """The split at the run's training resolution with the keys the analyses read (the run's
    HDF5 cache when the config uses one, as `cross eval` does)."""
    cache = cache_path(cfg.data, run_dir, split, data_root) if run_dir is not None else None
    ds = make_dataset(cfg.data, Path(data_root), split, noise=None, experiment_seed=cfg.seed,
                      cache=cache, mono=False, keys=FEATURE_KEYS)
    if len(ds) == 0:
        raise ValueError(f"{data_root}: split '{split}' has no samples to analyse.")
    if max_samples is not None and max_samples < len(ds):
        ds = Subset(ds, range(max_samples))
    return ds


def _hwc(t: torch.Tensor) -> np.ndarray:
    return t.permute(1, 2, 0).float().cpu().numpy()


def iter_pairs(cfg: TrainConfig, data_root: Path, split: str, sources: dict[str, Source],
               device: torch.device, *, run_dir: Path | None = None,
               max_samples: int | None = None, progress: bool = False) -> Iterator[PairFeatures]:
    """Every pair of `split` (the first max_samples), in split order, with each source's output."""
    ds = split_dataset(cfg, data_root, split, run_dir, max_samples)
    loader = DataLoader(ds, batch_size=cfg.eval.batch_size, shuffle=False, collate_fn=collate,
                        num_workers=cfg.data.num_workers)
    if progress:
        loader = tqdm(loader, desc=f"features {split}", unit="batch", leave=False)
    index = 0
    for batch in loader:
        cpu = batch
        batch = batch.to(device)
        outs = {name: fn(batch) for name, fn in sources.items()}
        for i, sid in enumerate(cpu.sample_id):
            yield PairFeatures(
                index=index, sample_id=sid,
                ground_camera=cpu.ground_camera.index(slice(i, i + 1)),
                ground_rgb=_hwc(cpu.ground[i]), sat_rgb=_hwc(cpu.sat[i]),
                ground_semantic=cpu.ground_semantic[i].numpy(),
                sat_semantic=cpu.sat_semantic[i].numpy(),
                ground_depth=cpu.ground_depth[i, 0].numpy(),
                ground_instance=cpu.ground_instance[i].numpy(),
                sources={name: o[i] for name, o in outs.items()})
            index += 1
