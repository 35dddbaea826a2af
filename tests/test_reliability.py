"""Reliability promises (docs/reliability.md): bad input is one sentence before any work, a
finished dataset or run is never damaged, checkpoints are trusted only if this tool wrote
them and their weights are finite, best.pt and latest.pt agree after a kill."""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from simworld.config import ConfigError
from simworld.dataset.errors import DatasetError

from cross.train import checkpoint as ckpt
from cross.train import trainer
from cross.train.config import load_train_config

from conftest import ROOT, TINY, TRAIN_TINY


def _tree(root: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under root (what 'nothing damaged' compares)."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _cli(tool: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", f"{tool}.cli", *args], capture_output=True,
                          text=True, cwd=ROOT)


def _one_sentence(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def _tiny_cfg(**optim):
    cfg = load_train_config(TRAIN_TINY)
    return cfg.model_copy(update={"optim": cfg.optim.model_copy(update=optim)})


# -- YAML --------------------------------------------------------------------------------------

def _scenario_with(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scen.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("tool,args", [("simworld", ["generate", "{f}", "--out", "{o}"]),
                                       ("cross", ["train", "{f}", "--data", "{o}", "--out", "{o}"])])
def test_binary_yaml_is_one_sentence(tmp_path, tool, args):
    f = tmp_path / "bin.yaml"
    f.write_bytes(b"\xff\xfe\x00\x81 not text")
    r = _cli(tool, *[a.format(f=f, o=tmp_path / "o") for a in args])
    _one_sentence(r, str(f), "UTF-8")
    assert not (tmp_path / "o").exists()


def test_duplicate_yaml_keys_are_refused(tmp_path):
    from simworld.scenario import load_scenario
    p = _scenario_with(tmp_path, TINY.read_text() + "\nseed: 3\nseed: 4\n")
    with pytest.raises(ConfigError, match="'seed' appears twice"):
        load_scenario(p)


def test_merge_keys_may_be_overridden():
    """'<<: *anchor' then an explicit key is YAML's override idiom, not a duplicate."""
    from simworld.config import load_yaml
    doc_path = ROOT / "scenarios/experiments/sweep-appearance-short.yaml"
    assert load_yaml(doc_path)["name"]


@pytest.mark.parametrize("value,words", [("true", "not a boolean"), ('"6"', "not the string"),
                                         ("100000000000000000000", "<= 1000000")])
def test_counts_are_strict(tmp_path, value, words):
    from simworld.scenario import load_scenario
    doc = yaml.safe_load(TINY.read_text())
    doc["splits"]["train"] = "@@"
    p = _scenario_with(tmp_path, yaml.safe_dump(doc).replace("'@@'", value))
    with pytest.raises(ConfigError, match="splits.train") as e:
        load_scenario(p)
    assert words in str(e.value)


@pytest.mark.parametrize("key,value", [("optim.lr", ".inf"), ("optim.weight_decay", ".nan"),
                                       ("data.ground_size", "[true, 16]"),
                                       ("optim.max_steps", "100000000000000000000"),
                                       ("optim.batch_size", "true")])
def test_float_settings_are_finite_and_typed(tmp_path, key, value):
    doc = yaml.safe_load(TRAIN_TINY.read_text())
    section, leaf = key.split(".")
    doc[section][leaf] = "@@"
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(doc).replace("'@@'", value))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_train_config(p)


def test_workers_beyond_the_machine_are_refused(tmp_path):
    r = _cli("simworld", "generate", str(TINY), "--out", str(tmp_path / "o"),
             "--workers", str(100 * (os.cpu_count() or 1)))
    _one_sentence(r, "--workers", "per CPU")
    assert not (tmp_path / "o").exists()


# -- output folders ----------------------------------------------------------------------------

def test_out_below_a_file_is_one_sentence(tmp_path, tiny_dataset):
    f = tmp_path / "file"
    f.write_text("x")
    _one_sentence(_cli("simworld", "generate", str(TINY), "--out", str(f / "ds")), str(f))
    _one_sentence(_cli("cross", "train", str(TRAIN_TINY), "--data", str(tiny_dataset),
                       "--out", str(f / "run")), str(f))
    _one_sentence(_cli("simworld", "export", "vigor", str(tiny_dataset), "--out",
                       str(f / "x")), str(f))
    assert f.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_parent_is_one_sentence(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        _one_sentence(_cli("simworld", "generate", str(TINY), "--out", str(ro / "ds")),
                      "not writable")
    finally:
        ro.chmod(0o700)


def test_train_never_writes_into_a_dataset(tiny_dataset, tmp_path):
    before = _tree(tiny_dataset)
    for out in (tiny_dataset, tiny_dataset / "runs" / "a"):
        with pytest.raises(ConfigError, match="inside the dataset"):
            trainer.train(_tiny_cfg(max_steps=1), tiny_dataset, out, progress=False)
    assert _tree(tiny_dataset) == before


def test_train_refuses_a_run_folder_without_resume(tiny_dataset, tmp_path):
    """A run killed before its first checkpoint still has logs: they are not overwritten."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "train_log.jsonl").write_text('{"step": 1, "loss": 1.0}\n')
    with pytest.raises(ConfigError, match=r"already holds a run \(train_log.jsonl\)"):
        trainer.train(_tiny_cfg(max_steps=1), tiny_dataset, run, progress=False)
    assert (run / "train_log.jsonl").read_text() == '{"step": 1, "loss": 1.0}\n'


# -- finished datasets and concurrent writers --------------------------------------------------

def test_resume_of_a_finished_dataset_changes_nothing(tiny_dataset, tmp_path):
    import shutil

    from simworld.generate import generate
    ds = tmp_path / "ds"
    shutil.copytree(tiny_dataset, ds)
    before = _tree(ds)
    r = _cli("simworld", "generate", str(TINY), "--out", str(ds), "--resume", "--limit", "3")
    _one_sentence(r, "never changed", "without --limit")
    assert _tree(ds) == before and not (ds / ".simworld-writing.json").exists()
    doc = generate(TINY, ds, resume=True, progress=False)     # the same request: nothing to do
    assert doc["_timing"]["rendered"] == 0 and _tree(ds) == before
    assert _cli("simworld", "verify", str(ds)).returncode == 0


def test_second_writer_is_refused_with_the_holders_pid(tmp_path):
    from simworld.dataset.writer import DatasetWriter
    out = tmp_path / "ds"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from simworld.dataset.writer import "
         "lock_folder; lock_folder(sys.argv[1]); print('locked', flush=True); time.sleep(60)",
         str(out)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(DatasetError, match=f"PID {holder.pid}"):
            DatasetWriter.create(out, {"name": "x"})
        assert list(out.iterdir()) == []            # nothing written by the refused writer
    finally:
        holder.kill()
        holder.wait()
    DatasetWriter.create(out, {"name": "x"})       # the lock went with its holder


# -- checkpoints -------------------------------------------------------------------------------

class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned > /dev/null",))


@pytest.mark.parametrize("damage", ["empty", "truncated", "malicious", "foreign"])
def test_damaged_checkpoint_is_one_sentence(tiny_run, tiny_dataset, tmp_path, damage):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    best = run / "best.pt"
    data = best.read_bytes()
    best.write_bytes({"empty": b"", "truncated": data[: len(data) // 2],
                      "malicious": pickle.dumps(_Evil()),
                      "foreign": b""}[damage])
    if damage == "foreign":
        torch.save({"weights": torch.zeros(3)}, best)
    with pytest.raises(ckpt.CheckpointError, match="not a checkpoint this tool wrote"):
        ckpt.load(best)
    r = _cli("cross", "eval", str(run), "--data", str(tiny_dataset), "--split", "val",
             "--max-samples", "1")
    _one_sentence(r, str(best), "not a checkpoint this tool wrote")
    assert "weights_only" not in r.stderr


def test_truncated_latest_is_one_sentence_on_resume(tiny_run, tiny_dataset, tmp_path):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    latest = run / "latest.pt"
    latest.write_bytes(latest.read_bytes()[:1000])
    r = _cli("cross", "train", str(TRAIN_TINY), "--data", str(tiny_dataset), "--out", str(run),
             "--resume")
    _one_sentence(r, str(latest), "not a checkpoint this tool wrote")


def test_nonfinite_weights_are_never_saved_nor_evaluated(tiny_run, tiny_dataset, tmp_path):
    import shutil
    state = ckpt.load(tiny_run / "best.pt")
    name = next(k for k, v in state["model"].items() if v.is_floating_point())
    state["model"][name] = torch.full_like(state["model"][name], math.nan)
    with pytest.raises(ckpt.CheckpointError, match="not finite"):
        ckpt.save_atomic(state, tmp_path / "x.pt")
    assert not (tmp_path / "x.pt").exists()
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    torch.save(state, run / "best.pt")          # as a foreign writer could
    r = _cli("cross", "eval", str(run), "--data", str(tiny_dataset), "--split", "val",
             "--max-samples", "1")
    _one_sentence(r, "not finite")


def test_training_stops_before_nonfinite_weights(tiny_dataset, tmp_path, monkeypatch):
    """An update that overflows the weights (the loss and gradient still finite) stops
    training; no checkpoint ever holds such weights."""
    build = trainer.build_optimizer

    def overflowing(cfg, model):
        opt = build(cfg, model)
        calls = {"n": 0}

        def hook(optimizer, args, kwargs):
            calls["n"] += 1
            if calls["n"] == 3:
                optimizer.param_groups[0]["params"][0].data.fill_(math.inf)
        opt.register_step_post_hook(hook)
        return opt

    monkeypatch.setattr(trainer, "build_optimizer", overflowing)
    run = tmp_path / "run"
    with pytest.raises(trainer.TrainingError, match="non-finite weights .* at step 3"):
        trainer.train(_tiny_cfg(max_steps=6), tiny_dataset, run, progress=False)
    for name in ("latest.pt", "best.pt"):
        if (run / name).exists():
            assert not ckpt.nonfinite_tensors(ckpt.load(run / name)["model"])


def test_kill_between_best_and_latest_writes(tiny_dataset, tmp_path, monkeypatch):
    """Killed between the two checkpoint writes of an improving validation: after resume,
    best.pt is the best validated step that latest.pt records (both orders of the writes
    leave one file ahead; only best-first heals on resume)."""
    cfg = _tiny_cfg(max_steps=20)                    # validation at steps 10 and 20
    run = tmp_path / "run"
    values = iter([9.0, 8.0, 7.0, 6.0])              # every validation improves
    monkeypatch.setattr(trainer, "validate_model", lambda *a: {
        "val_loc_median_m": next(values), "val_ori_median_deg": 0.0, "n": 1, "setting": "s"})
    save = ckpt.save_atomic
    at_20 = []

    class Killed(BaseException):
        pass

    def killing_save(obj, path):
        if obj["step"] == 20:
            at_20.append(Path(path).name)
            if len(at_20) == 2:
                raise Killed()                       # the second write of step 20 never lands
        save(obj, path)
    monkeypatch.setattr(ckpt, "save_atomic", killing_save)
    run.mkdir()
    (run / ".latest.pt.tmp-99999").write_bytes(b"half")    # a stale temporary file
    with pytest.raises(Killed):
        trainer.train(cfg, tiny_dataset, run, resume=True, progress=False)
    monkeypatch.setattr(ckpt, "save_atomic", save)
    assert at_20 == ["best.pt", "latest.pt"] and ckpt.load(run / "latest.pt")["step"] == 10
    trainer.train(cfg, tiny_dataset, run, resume=True, progress=False)
    latest, best = ckpt.load(run / "latest.pt"), ckpt.load(run / "best.pt")
    assert latest["step"] == 20 and best["step"] == latest["best_step"] == 20
    assert best["best_val"] == latest["best_val"]
    assert not list(run.glob(".*.tmp-*"))


def test_reconcile_copies_latest_when_best_was_never_written(tmp_path):
    """Runs of older versions wrote latest first: a kill could leave best.pt behind."""
    model = {"w": torch.ones(2)}
    old = {"step": 5, "model": model, "optim": {}, "best_val": 3.0, "best_step": 5,
           "config": "{}", "dataset_fingerprint": "f", "world_size": 1}
    ckpt.save_atomic({**old, "step": 2, "best_step": 2, "best_val": 4.0}, tmp_path / "best.pt")
    out = ckpt.reconcile_best(tmp_path, old)
    assert out["best_step"] == 5 and ckpt.load(tmp_path / "best.pt")["step"] == 5


# -- disk full ---------------------------------------------------------------------------------

def test_disk_full_during_generation_then_resume(tiny_dataset, tmp_path, monkeypatch, capsys):
    import errno

    from simworld import cli
    from simworld.dataset import writer
    write = writer.atomic_write_bytes
    calls = {"n": 0}

    def full_disk(path, data, **kw):
        calls["n"] += 1
        if calls["n"] == 40:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        write(path, data, **kw)
    monkeypatch.setattr(writer, "atomic_write_bytes", full_disk)
    out = tmp_path / "ds"
    assert cli.main(["generate", str(TINY), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no space left on the device" in err and len(err.strip().splitlines()) == 1
    monkeypatch.setattr(writer, "atomic_write_bytes", write)
    assert cli.main(["generate", str(TINY), "--out", str(out), "--resume", "--quiet"]) == 0
    from simworld.dataset.reader import read_dataset_json
    assert read_dataset_json(out)["fingerprint"] == read_dataset_json(tiny_dataset)["fingerprint"]


def test_disk_full_during_a_checkpoint_save(tiny_dataset, tmp_path, monkeypatch, capsys):
    from cross import cli
    save = torch.save
    calls = {"n": 0}

    def full_disk(obj, f, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 2:   # the second checkpoint (step 10's pair is best, then latest)
            raise RuntimeError("[enforce fail at inline_container.cc] . PytorchStreamWriter "
                               "failed writing file data/0: file write failed")
        save(obj, f, *a, **kw)
    monkeypatch.setattr(torch, "save", full_disk)
    run = tmp_path / "run"
    args = ["train", str(TRAIN_TINY), "--data", str(tiny_dataset), "--out", str(run),
            "--max-steps", "12", "--no-progress"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "could not be written" in err and len(err.strip().splitlines()) == 1
    assert not list(run.glob(".*.tmp-*"))
    monkeypatch.setattr(torch, "save", save)
    assert cli.main(args + ["--resume"]) == 0
    assert ckpt.load(run / "latest.pt")["step"] == 12


# -- datasets are not trusted beyond what they say ---------------------------------------------

def _copy(tiny_dataset, tmp_path) -> Path:
    import shutil
    ds = tmp_path / "ds"
    shutil.copytree(tiny_dataset, ds)
    return ds


def _edit_splits(ds: Path, fn) -> None:
    import json
    doc = json.loads((ds / "dataset.json").read_text())
    fn(doc["splits"])
    (ds / "dataset.json").write_text(json.dumps(doc))


def _verify_problems(ds: Path) -> list[str]:
    from simworld.dataset.verify import verify
    return [str(p) for p in verify(ds)]


@pytest.mark.parametrize("edit,words", [
    (lambda s: s["train"].append("../../etc"), "not a valid id"),
    (lambda s: s["train"].append("/abs/path"), "not a valid id"),
    (lambda s: s["train"].append(s["test_same"][0]), "listed in both split"),
    (lambda s: s["train"].append(s["test_same"].pop(0)), "lists the sample in 'train'"),
])
def test_split_ids_are_plain_disjoint_and_agree_with_meta(tiny_dataset, tmp_path, edit, words):
    ds = _copy(tiny_dataset, tmp_path)
    _edit_splits(ds, edit)
    assert any(words in p for p in _verify_problems(ds)), _verify_problems(ds)
    with pytest.raises((ConfigError, DatasetError), match=words):   # before any step
        trainer.train(_tiny_cfg(max_steps=1), ds, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "latest.pt").exists()


def test_nonfinite_array_values_are_refused(tiny_dataset, tmp_path):
    """NaN written into a correctly sized depth file, with meta.json's hash updated too (so
    only the value check can catch it): training refuses it, naming the file."""
    import io
    import json

    import numpy as np
    ds = _copy(tiny_dataset, tmp_path)
    sid = json.loads((ds / "dataset.json").read_text())["splits"]["train"][0]
    f = ds / "samples" / sid / "ground_depth.npy"
    depth = np.load(f)
    depth[3, 4] = np.nan
    buf = io.BytesIO()
    np.save(buf, depth)
    f.write_bytes(buf.getvalue())
    meta_path = ds / "samples" / sid / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["files"]["ground_depth.npy"] = hashlib.sha256(buf.getvalue()).hexdigest()
    meta_path.write_text(json.dumps(meta))
    with pytest.raises((ConfigError, DatasetError), match="ground_depth.npy: holds 1 value"):
        trainer.train(_tiny_cfg(max_steps=1), ds, tmp_path / "run", progress=False)


def test_changed_file_fails_the_cache_hash_check(tiny_dataset, tmp_path):
    import json

    import numpy as np

    from simworld.dataset.reader import read_array, read_meta
    ds = _copy(tiny_dataset, tmp_path)
    sid = json.loads((ds / "dataset.json").read_text())["splits"]["train"][0]
    f = ds / "samples" / sid / "satellite_height.npy"
    h = np.load(f)
    np.save(f, h + 1.0)                       # plausible values, different bytes
    meta = read_meta(ds, sid, "train")
    assert read_array(ds, meta, "satellite_height").shape == h.shape   # values pass
    with pytest.raises(DatasetError, match="sha256 differs"):
        read_array(ds, meta, "satellite_height", check_hash=True)
    with pytest.raises((ConfigError, DatasetError), match="sha256 differs"):
        trainer.train(_tiny_cfg(max_steps=1), ds, tmp_path / "run", progress=False)


def test_fifo_and_escaping_symlink_are_refused_not_hung(tiny_dataset, tmp_path):
    import json
    ds = _copy(tiny_dataset, tmp_path)
    sids = json.loads((ds / "dataset.json").read_text())["splits"]["train"]
    fifo = ds / "samples" / sids[0] / "ground.png"
    fifo.unlink()
    os.mkfifo(fifo)
    link = ds / "samples" / sids[1] / "satellite.png"
    outside = tmp_path / "outside.png"
    outside.write_bytes(link.read_bytes())
    link.unlink()
    link.symlink_to(outside)
    r = subprocess.run([sys.executable, "-m", "simworld.cli", "verify", str(ds)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode != 0
    assert "is a FIFO, not a regular file" in r.stdout + r.stderr
    assert "leads outside the dataset" in r.stdout + r.stderr
    from simworld.dataset.reader import read_array, read_meta
    with pytest.raises(DatasetError, match="FIFO"):
        read_array(ds, read_meta(ds, sids[0]), "ground_rgb")
    with pytest.raises(DatasetError, match="outside the dataset"):
        read_array(ds, read_meta(ds, sids[1]), "satellite_rgb")


# -- the PNG encoding ------------------------------------------------------------------------

def test_unfinished_dataset_of_another_encoding_is_not_resumed(tmp_path):
    """A dataset started by a version that wrote PNGs at zlib level 6 is not finished by this
    one (its samples would mix two byte encodings of the same content)."""
    import json

    from simworld.dataset.writer import DatasetWriter
    out = tmp_path / "ds"
    DatasetWriter.create(out, {"name": "x"})
    from simworld.dataset import writer
    writer.unlock_folder(out)
    marker = out / ".simworld-writing.json"
    doc = json.loads(marker.read_text())
    del doc["encoding"]                                   # as the older versions wrote it
    marker.write_text(json.dumps(doc))
    before = _tree(out)
    with pytest.raises(DatasetError, match="writes samples with {'png_zlib_level': 6}"):
        DatasetWriter.create(out, {"name": "x"}, resume=True)
    assert _tree(out) == before


def test_datasets_of_the_older_encoding_still_verify(tiny_dataset, tmp_path):
    import json
    import shutil

    from simworld.dataset.verify import verify
    ds = tmp_path / "old"
    shutil.copytree(tiny_dataset, ds)
    from simworld.dataset.io import ENCODING
    doc = json.loads((ds / "dataset.json").read_text())
    assert doc["encoding"] == ENCODING
    del doc["encoding"]                                   # dataset.json of an older version
    (ds / "dataset.json").write_text(json.dumps(doc))
    assert verify(ds) == []


def test_png_written_with_zlib_as_older_versions_did_reads_back_equal(tiny_dataset):
    """Datasets before 2026-12-22 hold PNGs deflated by Python's zlib (level 6, then 2); today
    libdeflate writes them. The same filtered rows under either stream decode to one array,
    and libdeflate's stream inflates with zlib (what every PNG reader uses)."""
    import struct
    import zlib

    import numpy as np

    from simworld.dataset.io import decode_png, encode_png
    from simworld.dataset.reader import read_array, read_meta
    sid = sorted(p.name for p in (tiny_dataset / "samples").iterdir())[0]
    meta = read_meta(tiny_dataset, sid)
    for name in ("ground_rgb", "ground_instance", "satellite_semantic"):
        a = read_array(tiny_dataset, meta, name)
        new = encode_png(a)
        # rebuild the IDAT with zlib over the same filtered rows, as the older encoder wrote it
        n = struct.unpack(">I", new[33:37])[0]
        assert new[37:41] == b"IDAT"
        rows = zlib.decompress(new[41:41 + n])
        for level in (6, 2):
            body = b"IDAT" + zlib.compress(rows, level)
            old = (new[:33] + struct.pack(">I", len(body) - 4) + body
                   + struct.pack(">I", zlib.crc32(body)) + new[45 + n:])
            assert old != new
            assert np.array_equal(decode_png(old), a) and np.array_equal(decode_png(new), a)
