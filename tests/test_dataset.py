"""Dataset layout, deterministic I/O, writer (atomicity, resume), fingerprint and verify."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from simworld.dataset import DatasetError
from simworld.dataset.io import (
    atomic_write_bytes, decode_png, encode_npy, encode_png, is_temp_name, read_npy, read_png,
)
from simworld.dataset.layout import SPLITS, build_meta, validate_meta
from simworld.dataset.manifest import WRITING_MARKER
from simworld.dataset.reader import read_sample
from simworld.dataset.synthetic import make_sample, write_towns
from simworld.dataset.verify import report, verify
from simworld.dataset.writer import DatasetWriter, encode_sample
from simworld.geometry import OrthoCamera, PinholeCamera, pinhole_intrinsics

SCENARIO = {"name": "unit", "seed": 7, "towns": 1}
REPO = Path(__file__).resolve().parents[1]


def build(root: Path, n: int = 4, scenario=SCENARIO, order=None, tweak=None) -> dict:
    """Write n synthetic samples (one per split where possible) and finalize."""
    samples = [make_sample(f"s{i:03d}", split=SPLITS[i % 4], model="equirect" if i % 2 else "pinhole",
                           semi=(i == 1), seed=3) for i in range(n)]
    if tweak:
        tweak(samples)
    w = DatasetWriter.create(root, scenario)
    for i in (order or range(n)):
        w.write_sample(samples[i])
    w.write_town_files("town0", {"town.json": b'{"roads": []}\n', "scene.usdc": b"usd bytes"})
    splits = {s: [x.sample_id for x in samples if x.meta["split"] == s] for s in SPLITS}
    return w.finalize(scenario, splits, "0.1.0", extra={"libraries": {"numpy": np.__version__}})


# ---------------------------------------------------------------------------------------------
# encoders and readers


def test_png_round_trip_and_deterministic_bytes():
    rng = np.random.default_rng(0)
    for a in (rng.integers(0, 256, (24, 40, 3), dtype=np.uint8),
              rng.integers(0, 7, (24, 40), dtype=np.uint8),
              rng.integers(0, 65536, (24, 40), dtype=np.uint16)):
        b = encode_png(a)
        assert b == encode_png(a.copy())  # identical arrays, identical bytes
        back = decode_png(b)
        assert back.dtype == a.dtype and np.array_equal(back, a)
    import io

    from PIL import Image  # an independent decoder agrees (16-bit stays 16-bit)
    a16 = rng.integers(0, 65536, (8, 16), dtype=np.uint16)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(encode_png(a16)))).astype(np.uint16), a16)
    with pytest.raises(ValueError):
        encode_png(np.zeros((4, 4), np.float32))


def test_png_rows_use_the_fixed_filter_of_their_kind():
    """RGB rows are stored unfiltered, label rows (class / instance ids) Up-filtered
    (PNG_DEFLATE), every row with the same filter byte, and the rows inflate back to the image
    under that filter's definition."""
    import struct
    import zlib

    from simworld.dataset.io import PNG_DEFLATE
    assert (PNG_DEFLATE["rgb"]["filter"], PNG_DEFLATE["labels"]["filter"]) == ("none", "up")
    rng = np.random.default_rng(5)
    for a, kind, bpp in ((rng.integers(0, 256, (9, 11, 3), dtype=np.uint8), 0, 3),
                         (rng.integers(0, 7, (9, 11), dtype=np.uint8), 2, 1),
                         (rng.integers(0, 65536, (9, 11), dtype=np.uint16), 2, 2)):
        b = encode_png(a)
        n = struct.unpack(">I", b[33:37])[0]
        assert b[37:41] == b"IDAT"
        rows = np.frombuffer(zlib.decompress(b[41:41 + n]), np.uint8).reshape(9, -1)
        assert (rows[:, 0] == kind).all()
        raw = (a.astype(">u2").view(np.uint8) if a.dtype == np.uint16 else a).reshape(9, -1)
        body = rows[:, 1:]
        back = body if kind == 0 else np.cumsum(body, axis=0, dtype=np.uint8)  # Up: add the row above
        assert np.array_equal(back, raw) and raw.shape[1] == 11 * bpp


def test_finalize_makes_the_samples_durable_before_dataset_json(tmp_path, monkeypatch):
    """Samples are written without an fsync each (a lost or truncated file fails its hash:
    test_partial_samples_are_detected_and_redone); finalize syncs the filesystem once, and
    before dataset.json, the marker that says the dataset is done, exists."""
    import simworld.dataset.writer as writer_mod
    root = tmp_path / "ds"
    w = DatasetWriter.create(root, SCENARIO)
    sample = make_sample("d0", split="train")
    fsyncs = []
    monkeypatch.setattr(os, "fsync", lambda fd: fsyncs.append(fd))
    w.write_sample(sample)
    assert fsyncs == []
    monkeypatch.undo()
    synced = []
    real = writer_mod.sync_filesystem
    monkeypatch.setattr(writer_mod, "sync_filesystem",
                        lambda path: synced.append((root / "dataset.json").exists()) or real(path))
    write_towns(w, [sample])
    w.finalize(SCENARIO, {"train": ["d0"]}, "0.1.0")
    assert synced == [False] and (root / "dataset.json").is_file() and verify(root) == []


def test_npy_bytes_deterministic():
    a = np.linspace(0, 1, 30, dtype=np.float64).reshape(5, 6)
    assert encode_npy(a) == encode_npy(a.astype(np.float32))
    assert np.load(__import__("io").BytesIO(encode_npy(a))).dtype == np.float32


def test_readers_name_damaged_and_missing_files(tmp_path):
    p = tmp_path / "x.png"
    atomic_write_bytes(p, encode_png(np.full((16, 16, 3), 9, np.uint8)))
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0x40
    p.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="x.png"):
        read_png(p)
    p.write_bytes(bytes(data[:30]))
    with pytest.raises(DatasetError, match="x.png"):
        read_png(p)
    with pytest.raises(DatasetError, match="missing.npy: file is missing"):
        read_npy(tmp_path / "missing.npy")
    (tmp_path / "bad.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(DatasetError, match="bad.npy"):
        read_npy(tmp_path / "bad.npy")


# ---------------------------------------------------------------------------------------------
# meta.json


def test_meta_has_spec_keys_and_consistent_pose():
    s = make_sample("a1", model="pinhole", x=3.0, y=-4.0, yaw_deg=30.0, z=1.5,
                    sequence=("drive1", 5))
    m = s.meta
    assert set(m) >= {"sample_id", "town_id", "split", "ground", "satellite", "sequence"}
    assert set(m["ground"]) >= {"model", "width", "height", "K", "T_world_cam", "pose"}
    assert m["ground"]["pose"] == {"x": 3.0, "y": -4.0, "yaw_deg": 30.0, "z": 1.5}
    T = np.array(m["ground"]["T_world_cam"])
    np.testing.assert_allclose(T[:3, 2], [np.cos(np.pi / 6), np.sin(np.pi / 6), 0], atol=1e-12)
    assert set(m["satellite"]) >= {"model", "size", "mpp", "center"}
    assert m["sequence"] == {"id": "drive1", "index": 5}


def test_meta_validation_sentences():
    m = make_sample("a2").meta
    bad = json.loads(json.dumps(m))
    bad["ground"]["pose"]["yaw_deg"] = 45.0  # T_world_cam no longer agrees
    with pytest.raises(DatasetError, match="disagrees"):
        validate_meta(bad)
    bad = json.loads(json.dumps(m))
    bad["split"] = "training"
    with pytest.raises(DatasetError, match="'split'"):
        validate_meta(bad)
    cam = PinholeCamera(100, 64, pinhole_intrinsics(100, 64, 90.0))  # 100 is not a multiple of 8
    with pytest.raises(DatasetError, match="multiples of 8"):
        build_meta("a3", "t", "train", cam, 0, 0, 1.6, 0, OrthoCamera(64, 0.5, (0, 0)))
    with pytest.raises(DatasetError, match="not a valid id"):
        build_meta("a,3", "t", "train", PinholeCamera(64, 64, pinhole_intrinsics(64, 64, 90)),
                   0, 0, 1.6, 0, OrthoCamera(64, 0.5, (0, 0)))


def test_sample_validation_refuses_wrong_shapes_and_dtypes():
    s = make_sample("a4")
    s.ground_semantic = s.ground_semantic.astype(np.int32)
    with pytest.raises(DatasetError, match="ground_semantic must be uint8"):
        s.validate()
    s = make_sample("a5")
    s.satellite_rgb = s.satellite_rgb[:-8]
    with pytest.raises(DatasetError, match="satellite_rgb has shape"):
        s.validate()


# ---------------------------------------------------------------------------------------------
# fingerprint and verify


def sha256sum_fingerprint(root: Path) -> str:
    """Independent reference: `find -type f | sort | xargs sha256sum | sha256sum` by hand."""
    lines = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            rel = Path(dirpath, f).relative_to(root).as_posix()
            if rel != "dataset.json":
                lines.append((rel, hashlib.sha256(Path(dirpath, f).read_bytes()).hexdigest()))
    text = "".join(f"{h}  {p}\n" for p, h in sorted(lines))
    return hashlib.sha256(text.encode()).hexdigest()


def test_fingerprint_matches_sha256sum(tmp_path):
    doc = build(tmp_path / "ds")
    assert doc["fingerprint"] == sha256sum_fingerprint(tmp_path / "ds")
    if subprocess.run(["which", "sha256sum"], capture_output=True).returncode == 0:
        out = subprocess.run("find . -type f ! -path ./dataset.json | sed 's,^\\./,,' | LC_ALL=C sort "
                             "| xargs sha256sum | sha256sum", shell=True, cwd=tmp_path / "ds",
                             capture_output=True, text=True, check=True).stdout.split()[0]
        assert out == doc["fingerprint"]
    stored = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert stored["format_version"] == 1
    assert stored["generator"] == {"name": "simworld", "version": "0.1.0"}
    assert stored["scenario"] == SCENARIO and stored["classes"]["3"] == "building"
    assert set(stored["splits"]) == set(SPLITS) and stored["libraries"]["numpy"]
    assert "towns/town0/town.json" in stored["files"] and WRITING_MARKER not in stored["files"]
    assert not (tmp_path / "ds" / WRITING_MARKER).exists()
    assert verify(tmp_path / "ds") == []


def test_identical_inputs_identical_fingerprint_whatever_the_order(tmp_path):
    a = build(tmp_path / "a")["fingerprint"]
    b = build(tmp_path / "b", order=[3, 1, 0, 2])["fingerprint"]
    assert a == b

    def tweak(samples):
        samples[2].ground_rgb[0, 0, 0] ^= 1
    assert build(tmp_path / "c", tweak=tweak)["fingerprint"] != a


def _write_one(args):
    root, i = args
    s = make_sample(f"s{i:03d}", split=SPLITS[i % 4], model="equirect" if i % 2 else "pinhole",
                    semi=(i == 1), seed=3)
    DatasetWriter(root).write_sample(s)  # a bare writer, as a worker process would hold
    return s.sample_id


def test_parallel_workers_give_the_same_fingerprint(tmp_path):
    import multiprocessing as mp
    ref = build(tmp_path / "seq")["fingerprint"]
    root = tmp_path / "par"
    DatasetWriter.create(root, SCENARIO)
    with mp.get_context("fork").Pool(2) as pool:
        ids = pool.map(_write_one, [(str(root), i) for i in (2, 0, 3, 1)])
    w = DatasetWriter(root)
    w.write_town_files("town0", {"town.json": b'{"roads": []}\n', "scene.usdc": b"usd bytes"})
    assert w.has_town_files("town0", ["town.json", "scene.usdc"])
    splits = {s: sorted(i for i in ids if SPLITS[int(i[1:]) % 4] == s) for s in SPLITS}
    doc = w.finalize(SCENARIO, splits, "0.1.0", extra={"libraries": {"numpy": np.__version__}})
    assert doc["fingerprint"] == ref
    with pytest.raises(DatasetError, match="plain file name"):
        w.write_town_files("town0", {"../evil": b"x"})


def test_verify_names_flipped_byte_missing_and_unexpected_files(tmp_path):
    root = tmp_path / "ds"
    build(root)
    target = root / "samples/s002/ground_depth.npy"
    data = bytearray(target.read_bytes())
    data[-3] ^= 0x01
    target.write_bytes(bytes(data))
    (root / "samples/s001/satellite_semi2.png").unlink()
    (root / "samples/s000/notes.txt").write_text("hi")
    probs = verify(root)
    kinds = {(p.kind, p.path) for p in probs}
    assert ("damaged", "samples/s002/ground_depth.npy") in kinds
    assert ("missing", "samples/s001/satellite_semi2.png") in kinds
    assert ("unexpected", "samples/s000/notes.txt") in kinds
    assert len(probs) == 3
    text = report(probs, root)
    assert "samples/s002/ground_depth.npy" in text and "3 problem(s)" in text


def test_verify_flags_tampered_manifest(tmp_path):
    root = tmp_path / "ds"
    build(root)
    doc = json.loads((root / "dataset.json").read_text())
    doc["fingerprint"] = "0" * 64
    (root / "dataset.json").write_text(json.dumps(doc))
    assert [p.kind for p in verify(root)] == ["fingerprint"]
    (root / "dataset.json").unlink()
    assert verify(root)[0].kind == "dataset.json"


# ---------------------------------------------------------------------------------------------
# output folder checks and resume


def test_refuses_unrelated_nonempty_out_and_touches_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    for resume in (False, True):
        with pytest.raises(DatasetError, match="not a simworld dataset"):
            DatasetWriter.create(out, SCENARIO, resume=resume)
    assert sorted(os.listdir(out)) == ["thesis.tex"] and (out / "thesis.tex").read_text() == "precious"
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(DatasetError, match="not a folder"):
        DatasetWriter.create(f, SCENARIO)


def test_resume_needs_flag_and_same_scenario(tmp_path):
    root = tmp_path / "ds"
    build(root)
    before = sha256sum_fingerprint(root)
    with pytest.raises(DatasetError, match="--resume"):
        DatasetWriter.create(root, SCENARIO)
    with pytest.raises(DatasetError, match="different scenario"):
        DatasetWriter.create(root, {**SCENARIO, "seed": 8}, resume=True)
    assert sha256sum_fingerprint(root) == before
    w = DatasetWriter.create(root, SCENARIO, resume=True)  # finished dataset: resumable
    assert all(w.is_complete(f"s{i:03d}") for i in range(4))
    # in-progress dataset (marker only, no dataset.json) is resumable too
    part = tmp_path / "part"
    w = DatasetWriter.create(part, SCENARIO)
    w.write_sample(make_sample("p0"))
    assert DatasetWriter.create(part, SCENARIO, resume=True).is_complete("p0")
    with pytest.raises(DatasetError, match="different scenario"):
        DatasetWriter.create(part, {"other": 1}, resume=True)


def test_partial_samples_are_detected_and_redone(tmp_path):
    root = tmp_path / "ds"
    samples = [make_sample(f"r{i}", split="train") for i in range(4)]
    w = DatasetWriter.create(root, SCENARIO)
    for s in samples:
        w.write_sample(s)
    expected = {s.sample_id: encode_sample(s) for s in samples}
    (root / "samples/r0/meta.json").unlink()                          # crash before the marker
    (root / "samples/r1/satellite.png").unlink()                      # file lost after it
    p = root / "samples/r2/ground_instance.png"                       # file damaged after it
    p.write_bytes(p.read_bytes()[:-5])
    (root / "samples/r3/.ground.png.tmp-1-abcd").write_bytes(b"half") # leftover temp file only
    w = DatasetWriter.create(root, SCENARIO, resume=True)
    assert [w.is_complete(f"r{i}") for i in range(4)] == [False, False, False, True]
    kept = (root / "samples/r1/ground.png").stat().st_mtime_ns
    assert w.pending([s.sample_id for s in samples]) == ["r0", "r1", "r2"]
    for s in samples:
        if not w.is_complete(s.sample_id):
            w.write_sample(s)
    assert all(w.is_complete(s.sample_id) for s in samples)
    assert (root / "samples/r1/ground.png").stat().st_mtime_ns == kept  # intact file not rewritten
    for sid, files in expected.items():
        for name, data in files.items():
            assert (root / "samples" / sid / name).read_bytes() == data
    write_towns(w, samples)
    doc = w.finalize(SCENARIO, {"train": [s.sample_id for s in samples]}, "0.1.0")
    assert not (root / "samples/r3/.ground.png.tmp-1-abcd").exists()  # finalize cleans temp files
    assert verify(root) == [] and doc["fingerprint"] == sha256sum_fingerprint(root)


def test_finalize_refuses_incomplete_or_unlisted_samples(tmp_path):
    root = tmp_path / "ds"
    w = DatasetWriter.create(root, SCENARIO)
    w.write_sample(make_sample("f0", split="train"))
    w.write_sample(make_sample("f1", split="val"))
    with pytest.raises(DatasetError, match="towns/town0/scene.usdc: is missing"):
        w.finalize(SCENARIO, {"train": ["f0"], "val": ["f1"]}, "0.1.0")
    write_towns(w, [{"town_id": "town0"}])
    with pytest.raises(DatasetError, match="f1.*in no split"):
        w.finalize(SCENARIO, {"train": ["f0"]}, "0.1.0")
    with pytest.raises(DatasetError, match="says split 'val'"):
        w.finalize(SCENARIO, {"train": ["f0", "f1"]}, "0.1.0")
    (root / "samples/f1/meta.json").unlink()
    with pytest.raises(DatasetError, match="incomplete"):
        w.finalize(SCENARIO, {"train": ["f0"], "val": ["f1"]}, "0.1.0")
    with pytest.raises(DatasetError, match="unknown split"):
        w.finalize(SCENARIO, {"training": ["f0"]}, "0.1.0")
    assert not (root / "dataset.json").exists()


def test_read_sample_round_trip(tmp_path):
    root = tmp_path / "ds"
    s = make_sample("rt", model="equirect", semi=True)
    DatasetWriter.create(root, SCENARIO).write_sample(s)
    back = read_sample(root, "rt")
    for k, (_, a) in s.arrays().items():
        b = getattr(back, k)
        assert b.dtype == np.asarray(a).dtype and np.array_equal(b, a), k


# ---------------------------------------------------------------------------------------------
# crashes: SIGKILL in the middle of writing


_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from simworld.dataset.io import atomic_write_bytes
    path, n = sys.argv[1], int(sys.argv[2])
    a = np.full(n, 65, np.uint8).tobytes()
    b = np.full(n, 66, np.uint8).tobytes()
    atomic_write_bytes(path, a)
    print("ready", flush=True)
    while True:
        atomic_write_bytes(path, b)
        atomic_write_bytes(path, a)
""")

_CHILD_SAMPLE = textwrap.dedent("""
    import os, signal, sys
    from simworld.dataset import writer
    from simworld.dataset.synthetic import make_sample
    # SIGKILL itself just before its n-th file write: a kill that lands mid-sample by
    # construction, not by a timing that a fast or slow machine can miss
    die_at, writes, real_write = int(sys.argv[2]), 0, writer.atomic_write_bytes
    def write_or_die(*args, **kwargs):
        global writes
        writes += 1
        if writes == die_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return real_write(*args, **kwargs)
    writer.atomic_write_bytes = write_or_die
    w = writer.DatasetWriter(sys.argv[1])
    # two versions of one sample, so every rewrite really replaces files
    a = make_sample("big", width=512, height=256, sat_size=256, seed=0)
    b = make_sample("big", width=512, height=256, sat_size=256, seed=1)
    print("ready", flush=True)
    while True:
        w.write_sample(b)
        w.write_sample(a)
""")


def _run_and_kill(code: str, args: list[str], delay: float | None) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    p = subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE, env=env)
    assert p.stdout.readline().strip() == b"ready"
    if delay is not None:  # None: the child kills itself
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
    assert p.wait(timeout=60) == -signal.SIGKILL


def test_sigkill_never_leaves_a_partial_file(tmp_path):
    n = 8 << 20
    path = tmp_path / "blob.bin"
    rng = np.random.default_rng(1)
    for _ in range(6):
        _run_and_kill(_CHILD, [str(path), str(n)], float(rng.uniform(0.01, 0.2)))
        data = path.read_bytes()
        assert len(data) == n and len(set(data[:: 1 << 16])) == 1 and data[0] in (65, 66)
    # whatever a kill left behind is only ever a recognisable temporary name
    assert all(f == "blob.bin" or is_temp_name(f) for f in os.listdir(tmp_path))


def test_sigkill_mid_sample_is_detected_and_redone(tmp_path):
    root = tmp_path / "ds"
    DatasetWriter.create(root, SCENARIO)
    s = make_sample("big", width=512, height=256, sat_size=256, seed=0)
    versions = [encode_sample(s), encode_sample(make_sample("big", width=512, height=256,
                                                            sat_size=256, seed=1))]
    # the child writes b (over a, after the first round): writes 1-8 are its data files, 9
    # its meta.json; from 10 on it is rewriting a (whose meta.json it removed first)
    for die_at in (1, 5, 9, 10, 13):
        _run_and_kill(_CHILD_SAMPLE, [str(root), str(die_at)], None)
        d = root / "samples/big"
        for f in os.listdir(d):  # every final-named file is complete, whatever the moment
            if not is_temp_name(f):
                assert (d / f).read_bytes() in (versions[0][f], versions[1][f]), f
        w = DatasetWriter(root)
        complete = w.is_complete("big")
        assert complete == (d / "meta.json").exists()
        assert not complete, die_at  # every kill landed mid-sample, and it is detected
        w.write_sample(s)
        assert w.is_complete("big")
    write_towns(DatasetWriter(root), [{"town_id": "town0"}])
    doc = DatasetWriter(root).finalize(SCENARIO, {"train": ["big"]}, "0.1.0")
    assert verify(root) == [] and doc["fingerprint"] == sha256sum_fingerprint(root)
