"""simworld generate on scenarios/tiny.yaml: determinism, --limit, resume after SIGKILL,
verify, and the refusal of bad scenarios before any work."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from simworld.generate import generate

ROOT = Path(__file__).resolve().parents[1]


def _doc(path: Path) -> dict:
    return json.loads((path / "dataset.json").read_text())


def test_spec_layout_and_fingerprint(tiny_dataset):
    doc = _doc(tiny_dataset)
    assert doc["format_version"] == 1 and doc["generator"]["name"] == "simworld"
    assert set(doc["splits"]) == {"train", "val", "test_same", "test_cross"}
    assert [len(doc["splits"][s]) for s in ("train", "val", "test_same", "test_cross")] == [6, 2, 2, 2]
    assert doc["classes"]["6"] == "vehicle"
    # fingerprint exactly as SPEC: sha256 over sorted "<hash>  <path>\n" lines of every file
    import hashlib
    lines = []
    for p in sorted(q for q in tiny_dataset.rglob("*") if q.is_file() and q.name != "dataset.json"):
        rel = p.relative_to(tiny_dataset).as_posix()
        lines.append(f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {rel}\n")
    lines.sort(key=lambda l: l.split("  ", 1)[1])
    assert hashlib.sha256("".join(lines).encode()).hexdigest() == doc["fingerprint"]
    for sid in doc["splits"]["train"]:
        d = tiny_dataset / "samples" / sid
        for name in ("ground.png", "ground_depth.npy", "ground_semantic.png", "ground_instance.png",
                     "satellite.png", "satellite_height.npy", "satellite_semantic.png",
                     "satellite_instance.png", "satellite_semi1.png", "satellite_semi2.png",
                     "satellite_semi3.png", "meta.json"):
            assert (d / name).is_file(), name
    towns = list((tiny_dataset / "towns").iterdir())
    assert len(towns) == 2 and all((t / "scene.usdc").is_file() and (t / "town.json").is_file()
                                   for t in towns)


def test_true_position_in_central_quarter_and_semis_contain_it(tiny_dataset):
    """... and the semi-positive tiles lie on the tile's pixel lattice inside the square of
    `satellite_tiles_px`, the one render the generator crops them from."""
    from simworld.geometry import OrthoCamera, in_central_quarter
    from simworld.render.base import _shared_lattice_window
    from simworld.sampling import satellite_tiles_px
    from simworld.scenario import load_scenario
    side = satellite_tiles_px(load_scenario(ROOT / "scenarios" / "tiny.yaml"))
    doc = _doc(tiny_dataset)
    for sid in sum(doc["splits"].values(), []):
        m = json.loads((tiny_dataset / "samples" / sid / "meta.json").read_text())
        s, pose = m["satellite"], m["ground"]["pose"]
        xy = np.array([pose["x"], pose["y"]])
        uv = OrthoCamera(s["size"], s["mpp"], tuple(s["center"])).project(xy)
        assert in_central_quarter(uv, s["size"]), (sid, uv)
        assert len(s["semi_centers"]) == 3
        semis = [OrthoCamera(s["size"], s["mpp"], tuple(c)) for c in s["semi_centers"]]
        for cam in semis:
            uv = cam.project(xy)
            assert np.all((uv > 0) & (uv < s["size"])) and not in_central_quarter(uv, s["size"])
        window = _shared_lattice_window(semis, side)
        assert window is not None and window[0].size == side == s["size"] * 3 // 2, sid


def test_poses_never_inside_objects(tiny_dataset):
    """Every ground camera sees the world from outside: nothing closer than the clearance in
    its own depth image except the ground below it, and its ground pixel is road/developed."""
    doc = _doc(tiny_dataset)
    for sid in sum(doc["splits"].values(), []):
        d = tiny_dataset / "samples" / sid
        depth = np.load(d / "ground_depth.npy")
        from PIL import Image
        sem = np.asarray(Image.open(d / "ground_semantic.png"))
        hit = depth > 0
        # the lower hemisphere sees the ground at >= camera height, the upper one only objects
        upper = np.zeros_like(hit)
        upper[: depth.shape[0] // 2] = True
        assert np.all(depth[hit & upper] > 0.3), sid
        assert (sem[hit] != 0).all()


def test_workers_do_not_change_bytes(tiny_dataset, tmp_path):
    doc2 = generate(ROOT / "scenarios/tiny.yaml", tmp_path / "w2", workers=2, progress=False)
    assert doc2["fingerprint"] == _doc(tiny_dataset)["fingerprint"]


def test_limit_samples_equal_full_run_and_other_seed_differs(tiny_dataset, tmp_path):
    full = _doc(tiny_dataset)
    lim = generate(ROOT / "scenarios/tiny.yaml", tmp_path / "lim", limit=4, progress=False)
    assert all(len(lim["splits"][s]) == 1 for s in lim["splits"])  # one per split
    for path, h in lim["files"].items():
        assert full["files"][path] == h, path
    other = generate(ROOT / "scenarios/tiny.yaml", tmp_path / "seed", limit=4, seed=7, progress=False)
    assert other["fingerprint"] != lim["fingerprint"]
    assert set(other["files"].values()).isdisjoint(
        h for p, h in lim["files"].items() if p.startswith("samples/"))


def test_resume_after_sigkill_gives_same_fingerprint(tiny_dataset, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "simworld.cli", "generate", str(ROOT / "scenarios/tiny.yaml"),
           "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:  # kill once a few samples are complete
        if len(list(out.glob("samples/*/meta.json"))) >= 3:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "dataset.json").exists()  # an interrupted dataset never verifies
    r = subprocess.run([sys.executable, "-m", "simworld.cli", "verify", str(out)],
                       capture_output=True, text=True)
    assert r.returncode != 0
    # without --resume a non-empty --out is refused and left as it is
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "--resume" in r.stderr
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before
    doc = generate(ROOT / "scenarios/tiny.yaml", out, resume=True, progress=False)
    assert doc["fingerprint"] == _doc(tiny_dataset)["fingerprint"]
    assert doc["_timing"]["rendered"] < 12


def test_verify_names_damaged_file(tiny_dataset, tmp_path):
    import shutil
    ds = tmp_path / "copy"
    shutil.copytree(tiny_dataset, ds)
    ok = subprocess.run([sys.executable, "-m", "simworld.cli", "verify", str(ds)],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    target = ds / "samples" / "val_000001" / "ground_depth.npy"
    data = bytearray(target.read_bytes())
    data[-3] ^= 0x01
    target.write_bytes(bytes(data))
    (ds / "samples" / "train_000002" / "satellite_semantic.png").unlink()
    bad = subprocess.run([sys.executable, "-m", "simworld.cli", "verify", str(ds)],
                         capture_output=True, text=True)
    assert bad.returncode != 0
    assert "samples/val_000001/ground_depth.npy" in bad.stderr
    assert "samples/train_000002/satellite_semantic.png" in bad.stderr


BAD = [
    ("unknown key", {"ground": {"colour": 3}}, "ground.colour"),
    ("wrong type", {"splits": {"train": "many"}}, "splits.train"),
    ("out of range", {"transients": {"probability": 1.5}}, "transients.probability"),
    ("unknown choice", {"ground": {"model": "spherical"}}, "ground.model"),
    ("unknown style", {"towns": {"same_area": [{"style": "metropolis"}]}}, "style"),
    ("bad size", {"ground": {"width": 250, "height": 125}}, "multiples of 8"),
]


@pytest.mark.parametrize("what,patch,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_refused_before_work(tmp_path, what, patch, needle):
    import yaml
    data = yaml.safe_load((ROOT / "scenarios/tiny.yaml").read_text())

    def merge(a, b):
        for k, v in b.items():
            if isinstance(v, dict) and isinstance(a.get(k), dict):
                merge(a[k], v)
            else:
                a[k] = v
    merge(data, patch)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "existing"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = subprocess.run([sys.executable, "-m", "simworld.cli", "generate", str(bad), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and needle in lines[0] and "bad.yaml" in lines[0], r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_town_too_small_for_its_tiles_is_refused_before_work(tmp_path):
    import yaml
    data = yaml.safe_load((ROOT / "scenarios/tiny.yaml").read_text())
    data["towns"]["cross_area"][0]["size_m"] = 70
    bad = tmp_path / "small.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "new"
    r = subprocess.run([sys.executable, "-m", "simworld.cli", "generate", str(bad), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "towns.cross_area.0.size_m" in r.stderr, r.stderr
    assert not out.exists()


def test_stage_times_cover_every_process(tmp_path):
    """The per-stage totals (simworld.stages) include what the worker processes spent: with two
    workers the render, encode and write stages are non-zero in the driver's report."""
    from simworld.stages import STAGES
    doc = generate(ROOT / "scenarios/tiny.yaml", tmp_path / "ds", workers=2, limit=4,
                   progress=False)
    st = doc["_timing"]["stages"]
    assert set(st) <= set(STAGES)
    assert all(st.get(k, 0) > 0 for k in ("towns", "render", "encode", "write")), st
    assert st["render"] < 2 * doc["_timing"]["render_s"] + 1e-9   # 2 workers at most
