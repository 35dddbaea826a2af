"""Helpers the exports share: fake geographic coordinates and ortho tile resampling.

Fake lat/lon: a local tangent plane on a sphere of the WGS84 equatorial radius around a fixed
origin, linear in (east, north) so it inverts exactly:
lat = lat0 + north / R (degrees), lon = lon0 + east / (R cos lat0) (degrees).
Towns live in their own local frames, so each export places town k of a group `k * TOWN_SPACING_M`
metres east of the group's origin; the export's simworld_export.json records the offsets.
"""

from __future__ import annotations

import io
import math

import cv2
import numpy as np
from PIL import Image

from simworld.geometry import OrthoCamera

EARTH_RADIUS_M = 6378137.0
TOWN_SPACING_M = 10000.0


def enu_to_latlon(east, north, origin: tuple[float, float]):
    lat0, lon0 = origin
    lat = lat0 + np.degrees(np.asarray(north, float) / EARTH_RADIUS_M)
    lon = lon0 + np.degrees(np.asarray(east, float) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon


def latlon_to_enu(lat, lon, origin: tuple[float, float]):
    lat0, lon0 = origin
    north = np.radians(np.asarray(lat, float) - lat0) * EARTH_RADIUS_M
    east = np.radians(np.asarray(lon, float) - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return east, north


def resample_ortho(image: np.ndarray, src: OrthoCamera, dst: OrthoCamera, nearest: bool = False) -> np.ndarray:
    """`image` of tile `src` resampled onto tile `dst` (any centre, size, mpp); outside = 0.

    Pixel centres map through world coordinates with the SPEC ortho model; OpenCV's remap
    addresses pixel i at coordinate i, hence the -0.5.
    """

    c = np.arange(dst.size, dtype=np.float64) + 0.5
    # The ortho model is separable: u depends on x only, v on y only.
    xs = dst.center[0] + (c - dst.size / 2.0) * dst.mpp
    ys = dst.center[1] - (c - dst.size / 2.0) * dst.mpp
    us = src.size / 2.0 + (xs - src.center[0]) / src.mpp - 0.5
    vs = src.size / 2.0 - (ys - src.center[1]) / src.mpp - 0.5
    map_x = np.broadcast_to(us[None, :], (dst.size, dst.size)).astype(np.float32)
    map_y = np.broadcast_to(vs[:, None], (dst.size, dst.size)).astype(np.float32)
    return cv2.remap(image, map_x, map_y, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def resize_to(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """RGB resize in the half-pixel-centre convention (so intrinsics scale exactly)."""
    if image.shape[1] == width and image.shape[0] == height:
        return image
    shrink = width <= image.shape[1] and height <= image.shape[0]
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def encode_jpeg(rgb: np.ndarray, quality: int = 95) -> bytes:
    """JPEG bytes (Pillow, fixed quality, 4:4:4, no EXIF): deterministic for one libjpeg."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb)).save(buf, "JPEG", quality=quality, subsampling=0,
                                                    optimize=False)
    return buf.getvalue()
