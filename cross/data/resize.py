"""One sample at a training resolution (numpy): what the folder path and the cache share.

Ground RGB with OpenCV (INTER_AREA shrinking, INTER_LINEAR enlarging; both use the half-pixel
centre convention, so K scales exactly with the camera's `resized`); labels and depth by
picking the source pixel floor((i + 0.5) * W / Wg), the pixel containing the target pixel's
centre (never mixing surfaces). A camera that must keep its aspect (equirect 2:1) refuses others.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simworld.dataset.errors import DatasetError
from simworld.dataset.georef import resize_to
from simworld.dataset.reader import read_array
from simworld.geometry import ground_camera_from_meta, ortho_camera_from_meta


def nearest_index(n_src: int, n_dst: int) -> np.ndarray:
    """Source index of each target pixel: the source pixel containing its centre."""
    return np.minimum(((np.arange(n_dst) + 0.5) * (n_src / n_dst)).astype(np.int64), n_src - 1)


def resize_nearest(a: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest resize of a label / depth image (H, W[, C]) without mixing values."""
    if a.shape[0] == height and a.shape[1] == width:
        return a
    return a[nearest_index(a.shape[0], height)[:, None], nearest_index(a.shape[1], width)[None, :]]


resize_rgb = resize_to  # one RGB resize for the loader and the exports (georef.resize_to)


def check_sizes(ground_size, sat_size, ground: dict | None) -> None:
    """ground: a meta.json ground block whose camera must resize to ground_size."""
    if ground_size is not None:
        w, h = ground_size
        if w <= 0 or h <= 0 or w % 8 or h % 8:
            raise DatasetError(f"ground_size {w}x{h} must be positive multiples of 8.")
        if ground is not None:
            try:
                ground_camera_from_meta(ground).resized(w, h)
            except ValueError as e:
                raise DatasetError(f"ground_size {w}x{h}: {e}.") from None
    if sat_size is not None and (sat_size <= 0 or sat_size % 8):
        raise DatasetError(f"sat_size {sat_size} must be a positive multiple of 8.")


# ---------------------------------------------------------------------------------------------
# one sample at training resolution (numpy), shared by the folder path and the cache builder


def _chw(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a.transpose(2, 0, 1))


def resize_sample(read, meta: dict, ground_size, sat_size) -> dict[str, np.ndarray]:
    """One sample's arrays at training size from `read(field)` (SAMPLE_FILES names, e.g.
    'ground_rgb'): 'ground' (3, Hg, Wg) and 'sat' (3, S, S) uint8, the labels and depths
    (H, W) as stored."""
    g, s = meta["ground"], meta["satellite"]
    W, H = ground_size or (g["width"], g["height"])
    S = sat_size or s["size"]
    return {  # RGB channels-first, as torch wants them (and as the cache stores them)
        "ground": _chw(resize_rgb(read("ground_rgb"), W, H)),
        "ground_depth": resize_nearest(read("ground_depth"), W, H),
        "ground_semantic": resize_nearest(read("ground_semantic"), W, H),
        "ground_instance": resize_nearest(read("ground_instance"), W, H),
        "sat": _chw(resize_rgb(read("satellite_rgb"), S, S)),
        "sat_height": resize_nearest(read("satellite_height"), S, S),
        "sat_semantic": resize_nearest(read("satellite_semantic"), S, S),
    }


def load_resized(root: Path, meta: dict, ground_size, sat_size,
                 check_hash: bool = False) -> dict[str, np.ndarray]:
    """`resize_sample` of a sample on disk; `check_hash`: each file against meta.json."""
    return resize_sample(lambda field: read_array(root, meta, field, check_hash), meta,
                         ground_size, sat_size)


def cameras_at(meta: dict, ground_size, sat_size):
    """(ground camera, OrthoCamera) of a sample at the training resolution."""
    cam = ground_camera_from_meta(meta["ground"])
    if ground_size is not None:
        cam = cam.resized(*ground_size)
    sat = ortho_camera_from_meta(meta["satellite"])
    if sat_size is not None:
        sat = sat.resized(sat_size)
    return cam, sat
