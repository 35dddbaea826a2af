"""Deterministic encoders, atomic writes and readers that name the file they fail on.

Determinism: the PNG encoder below is written out here (fixed filter, fixed zlib level, no
timestamps, no optional chunks) instead of delegating to Pillow or OpenCV, whose defaults and
chunk choices change between releases. Identical arrays give identical bytes (given one zlib;
zlib's deflate output at a fixed level has been stable for decades). `.npy` files are
`np.save` of a C-contiguous array of a fixed dtype, whose header holds only dtype and shape.

Atomicity: `atomic_write_bytes` writes to a hidden temporary name in the same folder
(`.NAME.tmp-PID-RANDOM`), fsyncs it, then `os.replace`s it onto the final name and fsyncs the
folder (durable=False skips both fsyncs: atomic against a crash of the process, and for a
crash of the machine only where a hash check catches a lost file, as the dataset writer's
samples do; `sync_filesystem` is then the one durability point). A crash at any point leaves
either no file under the final name or the complete one; what a crash can leave is a
temporary file, which `is_temp_name` recognises.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import io
import json
import os
import stat
import struct
import uuid
import zlib
from pathlib import Path

import cv2
import imagecodecs
import numpy as np

from simworld.dataset.errors import DatasetError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Every PNG's IDAT is compressed by libdeflate (imagecodecs.deflate_encode, zlib format), with
# one fixed row filter and level per kind of image (PNG_DEFLATE; lossless at any choice):
# RGB rows unfiltered at level 1, label rows (class / instance ids) Up-filtered at level 2.
# Measured on 10 kitti-like and 12 vigor-like samples (2026-12-24) against the Sub filter at
# level 1 for all (2026-12-22 to 2026-12-24): RGB 20-30 % faster, tiles 11 % smaller, panoramas
# 9 % larger (a kitti-like view 2 % larger); labels twice as fast (libdeflate's level 1 is
# slower than its level 2 on long runs) and smaller. Per sample, kitti-like's 6 PNGs 15.3 ->
# 9.6 ms, vigor-like's 10 PNGs 35.6 -> 25.2 ms. Before that: libdeflate's Sub / level 1 against
# Python's zlib at level 2 (the choice until 2026-12-22), 40 against 72 ms on a vigor-like
# sample. The bytes depend on the libdeflate release, which is why pyproject pins imagecodecs;
# any zlib inflater reads them. Datasets of the older encodings (zlib level 6 before
# 2026-12-15, 2 after; libdeflate with Sub rows) have other bytes and fingerprints, and still
# verify and load.
# `ENCODING` goes into dataset.json and the in-progress marker, so an unfinished dataset is
# never resumed by a generator that writes other bytes; it also records how the renders are
# made: the semi-positive tiles (since 2026-12-21) and the positive tile's RGB (since
# 2026-12-22) cropped from one lit render of their bounding tile (Renderer.render_ortho_rgb_tiles;
# MuJoCo's shading there differs from a render of each tile by a few levels), panorama /
# fisheye depth whose step from the cube faces may neither double nor halve it (2026-12-22,
# simworld/render/cubemap.py), and large static meshes split into 48 m cells for view culling
# (2026-12-22, simworld/render/mujoco_backend.py: labels unchanged, depth within 3 mm, RGB
# within a level or two on a few hundred edge pixels).
PNG_DEFLATE = {"library": "libdeflate", "version": "1.25",
               "rgb": {"filter": "none", "level": 1}, "labels": {"filter": "up", "level": 2}}
_PNG_FILTER = {"none": 0, "up": 2}   # the PNG row filter types PNG_DEFLATE uses
ENCODING = {"png_deflate": PNG_DEFLATE, "semi_tiles": "cropped", "satellite_rgb": "cropped",
            "cube_depth": "guarded", "mesh_chunks_m": 48}
TEMP_MARK = ".tmp-"

try:   # syncfs(2), for sync_filesystem
    _LIBC = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    _LIBC.syncfs.argtypes = [ctypes.c_int]
except (OSError, AttributeError):
    _LIBC = None

# ---------------------------------------------------------------------------------------------
# hashing


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def check_regular(path: str | Path) -> None:
    """Refuse anything but a regular file (a FIFO would block the reader forever, a device
    or folder is never dataset content); symlinks are followed."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise DatasetError(f"{path}: file is missing.") from None
    except OSError as e:
        raise DatasetError(f"{path}: cannot be read ({e.strerror or e}).") from None
    if not stat.S_ISREG(mode):
        kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a folder" if stat.S_ISDIR(mode)
                else "a socket" if stat.S_ISSOCK(mode) else "a device")
        raise DatasetError(f"{path}: is {kind}, not a regular file; refused.")


def check_inside(root: str | Path, path: str | Path) -> None:
    """Refuse a dataset path that resolves outside the dataset (through a symlink)."""
    top = Path(root).resolve()
    if top != Path(path).resolve() and top not in Path(path).resolve().parents:
        raise DatasetError(f"{path}: leads outside the dataset {root} (a symlink); refused.")


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    """sha256 hex of a file's bytes; DatasetError naming the file if it cannot be read."""
    check_regular(path)
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while True:
                block = f.read(chunk)
                if not block:
                    break
                h.update(block)
    except OSError as e:
        raise DatasetError(f"{path}: cannot be read ({e.strerror or e}).") from None
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------
# encoders


def _deflate(data: np.ndarray, level: int) -> bytes:
    """zlib-format DEFLATE stream of `data` (libdeflate at `level`)."""
    return imagecodecs.deflate_encode(data, level=level)


def check_deflate_version() -> None:
    """Refuse to write with another libdeflate than PNG_DEFLATE names: its bytes would differ
    from every other machine's for the same scenario and seed."""
    have = imagecodecs.deflate_version().split()[-1]
    if have != PNG_DEFLATE["version"]:
        raise DatasetError(f"simworld writes PNGs with libdeflate {PNG_DEFLATE['version']} "
                           f"(imagecodecs==2026.3.6); this environment has libdeflate {have} "
                           "(imagecodecs " + imagecodecs.__version__ + "), whose bytes differ: "
                           "install the pinned version (pip install -e .).")


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(array: np.ndarray) -> bytes:
    """PNG bytes of an image array, identical for identical arrays.

    array: (H, W, 3) uint8 RGB, (H, W) uint8 grey (class ids) or (H, W) uint16 grey (instance
    ids, stored big-endian as PNG requires). Every row of an image uses one fixed filter
    (PNG_DEFLATE: none for RGB, Up for labels; a fixed choice unlike adaptive filtering).
    """
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[2] == 3 and a.dtype == np.uint8:
        color, depth = 2, 8
        raw = a.reshape(a.shape[0], -1)
    elif a.ndim == 2 and a.dtype == np.uint8:
        color, depth = 0, 8
        raw = a
    elif a.ndim == 2 and a.dtype == np.uint16:
        color, depth = 0, 16
        raw = a.astype(">u2").view(np.uint8).reshape(a.shape[0], -1)
    else:
        raise ValueError(f"encode_png takes (H, W, 3) uint8, (H, W) uint8 or (H, W) uint16, "
                         f"got {a.shape} {a.dtype}")
    h, w = a.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"encode_png got an empty image {a.shape}")
    raw = np.ascontiguousarray(raw)
    choice = PNG_DEFLATE["rgb" if color == 2 else "labels"]
    filtered = np.empty((h, raw.shape[1] + 1), np.uint8)
    filtered[:, 0] = _PNG_FILTER[choice["filter"]]
    if choice["filter"] == "none":
        filtered[:, 1:] = raw
    else:  # up
        filtered[0, 1:] = raw[0]
        np.subtract(raw[1:], raw[:-1], out=filtered[1:, 1:])  # uint8 arithmetic wraps mod 256
    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    return (PNG_SIGNATURE + _png_chunk(b"IHDR", ihdr)
            + _png_chunk(b"IDAT", _deflate(filtered, choice["level"]))
            + _png_chunk(b"IEND", b""))


def encode_npy(array: np.ndarray, dtype=np.float32) -> bytes:
    """`.npy` bytes (np.save, C order) of `array` cast to `dtype`."""
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(np.asarray(array, dtype=dtype)), allow_pickle=False)
    return buf.getvalue()


def encode_json(obj) -> bytes:
    """Canonical JSON bytes: sorted keys, 2-space indent, trailing newline, UTF-8."""
    return (json.dumps(obj, indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False)
            + "\n").encode("utf-8")


# ---------------------------------------------------------------------------------------------
# atomic writes


def is_temp_name(name: str) -> bool:
    """True for the temporary names `atomic_write_bytes` uses (leftovers of a crash)."""
    return name.startswith(".") and TEMP_MARK in name


def fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return  # some filesystems do not allow opening folders; the rename is still atomic
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def sync_filesystem(path: str | Path) -> None:
    """Flush every written file of the filesystem holding `path` to disk (Linux `syncfs`;
    `os.sync` where it is missing): one durability point for many files written without
    fsyncs."""
    fd = os.open(path, os.O_RDONLY)
    try:
        if _LIBC is not None and _LIBC.syncfs(fd) == 0:
            return
        os.sync()
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes, *, durable: bool = True) -> None:
    """Write `data` to `path` so that `path` is never seen incomplete (see module docstring).

    durable=False skips the fsyncs (still atomic against crashes of the process, not of the
    machine): for regenerable outputs such as exports, and for files a hash check guards
    with one `sync_filesystem` for all of them (the dataset writer's samples).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}{TEMP_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            if durable:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    if durable:
        fsync_dir(path.parent)


def atomic_write_json(path: str | Path, obj, *, durable: bool = True) -> None:
    atomic_write_bytes(path, encode_json(obj), durable=durable)


def atomic_write_text(path: str | Path, text: str, *, durable: bool = False) -> Path:
    """UTF-8 `text` written atomically (run folders, reports, town files: regenerable, so not
    fsynced by default). Returns the path."""
    atomic_write_bytes(path, text.encode("utf-8"), durable=durable)
    return Path(path)


# ---------------------------------------------------------------------------------------------
# readers


def read_bytes(path: str | Path) -> bytes:
    check_regular(path)
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise DatasetError(f"{path}: file is missing.") from None
    except OSError as e:
        raise DatasetError(f"{path}: cannot be read ({e.strerror or e}).") from None


def decode_png(data: bytes, source: str | Path = "<bytes>") -> np.ndarray:
    """Decode PNG bytes to (H, W, 3) uint8 RGB or (H, W) uint8/uint16; DatasetError if damaged.

    zlib checks the compressed stream and PNG chunk CRCs are checked here, so a flipped byte
    or a truncated file is an error, never a silently wrong image.
    """

    if not data.startswith(PNG_SIGNATURE):
        raise DatasetError(f"{source}: not a PNG file (damaged or truncated).")
    pos = len(PNG_SIGNATURE)
    while pos + 8 <= len(data):  # CRC walk: cheap, and catches damage the decoder would hide
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        end = pos + 12 + n
        if end > len(data):
            raise DatasetError(f"{source}: PNG is truncated.")
        if zlib.crc32(data[pos + 4:end - 4]) != struct.unpack(">I", data[end - 4:end])[0]:
            raise DatasetError(f"{source}: PNG chunk {kind.decode('latin-1')} is damaged (CRC mismatch).")
        pos = end
        if kind == b"IEND":
            break
    else:
        raise DatasetError(f"{source}: PNG is truncated (no IEND chunk).")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(f"{source}: PNG cannot be decoded (damaged).")
    if img.ndim == 3:
        img = np.ascontiguousarray(img[..., 2::-1])  # OpenCV decodes to BGR
    return img


def read_png(path: str | Path, dtype=None, ndim: int | None = None,
             data: bytes | None = None) -> np.ndarray:
    """Read a PNG written by `encode_png`. dtype / ndim, if given, are checked (DatasetError);
    `data`: the file's bytes when the caller has already read them."""
    img = decode_png(read_bytes(path) if data is None else data, path)
    if dtype is not None and img.dtype != np.dtype(dtype):
        raise DatasetError(f"{path}: expected a {np.dtype(dtype)} image, got {img.dtype}.")
    if ndim is not None and img.ndim != ndim:
        raise DatasetError(f"{path}: expected a {ndim}-D image, got shape {img.shape}.")
    return img


def read_npy(path: str | Path, dtype=np.float32, data: bytes | None = None) -> np.ndarray:
    """Read a .npy array (no pickles); DatasetError naming the file if missing or damaged;
    `data`: the file's bytes when the caller has already read them."""
    data = read_bytes(path) if data is None else data
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as e:  # numpy raises ValueError/OSError/EOFError variously
        raise DatasetError(f"{path}: not a valid .npy array ({e}).") from None
    if dtype is not None and arr.dtype != np.dtype(dtype):
        raise DatasetError(f"{path}: expected {np.dtype(dtype)}, got {arr.dtype}.")
    return arr


def read_json(path: str | Path):
    data = read_bytes(path)
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: not valid JSON ({e}).") from None
