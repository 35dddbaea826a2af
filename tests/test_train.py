"""cross train: loss goes down, resume == uninterrupted, non-finite stop, config refusal,
weak supervision never reads the hidden labels (through the trainer's data path)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import torch

from cross.train import checkpoint as ckpt
from cross.train.config import load_train_config
from cross.train.data import train_dataset, train_loader
from cross.train.distributed import DistInfo, step_loss
from cross.train.run_folder import build_model
from cross.train.trainer import TrainingError, train

from conftest import TRAIN_TINY


def _cfg(base, **optim):
    return base.model_copy(update={"optim": base.optim.model_copy(update=optim)})


def _log(run):
    return [json.loads(l) for l in (run / "train_log.jsonl").read_text().splitlines()]


def test_tiny_training_lowers_the_loss(tiny_dataset, tiny_train_config, tmp_path):
    cfg = _cfg(tiny_train_config, max_steps=40)
    cfg = cfg.model_copy(update={"eval": cfg.eval.model_copy(update={"val_every": 0})})
    res = train(cfg, tiny_dataset, tmp_path / "run", progress=False)
    log = _log(tmp_path / "run")
    assert res.step == 40 and [r["step"] for r in log] == list(range(1, 41))
    first = sum(r["loss"] for r in log[:6]) / 6
    last = sum(r["loss"] for r in log[-6:]) / 6
    assert last < first - 0.3, (first, last)
    state = ckpt.load(tmp_path / "run" / "latest.pt")     # weights_only=True
    assert state["step"] == 40 and (tmp_path / "run" / "best.pt").is_file()


def test_resume_continues_the_same_run(tiny_dataset, tiny_train_config, tmp_path):
    cfg = _cfg(tiny_train_config, max_steps=8)
    cfg = cfg.model_copy(update={"eval": cfg.eval.model_copy(update={"val_every": 0})})
    train(cfg, tiny_dataset, tmp_path / "a", progress=False)
    half = train(cfg, tiny_dataset, tmp_path / "b", max_steps=4, progress=False)
    assert half.step == 4 and half.stopped == "max_steps"
    # a crash after step 4 would leave extra log lines: resume must drop them
    with open(tmp_path / "b" / "train_log.jsonl", "a") as f:
        f.write(json.dumps({"step": 5, "loss": 123.0}) + "\n")
    with pytest.raises(Exception, match="--resume"):
        train(cfg, tiny_dataset, tmp_path / "b", progress=False)
    train(cfg, tiny_dataset, tmp_path / "b", resume=True, progress=False)
    la, lb = _log(tmp_path / "a"), _log(tmp_path / "b")
    assert [r["step"] for r in lb] == list(range(1, 9))
    for ra, rb in zip(la, lb):
        assert ra["loss"] == pytest.approx(rb["loss"], rel=1e-5, abs=1e-6)
        assert ra["lr"] == pytest.approx(rb["lr"])
    wa = ckpt.load(tmp_path / "a" / "latest.pt")["model"]
    wb = ckpt.load(tmp_path / "b" / "latest.pt")["model"]
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=1e-5, atol=1e-6)
    # resuming the finished run under another cache folder and test settings (the same
    # training) trains nothing and writes the new config into both checkpoints
    moved = cfg.model_copy(update={
        "data": cfg.data.model_copy(update={"cache_dir": str(tmp_path / "cache2")}),
        "eval": cfg.eval.model_copy(update={"settings": cfg.eval.settings[:1] * 2})})
    train(moved, tiny_dataset, tmp_path / "b", resume=True, progress=False)
    assert [r["step"] for r in _log(tmp_path / "b")] == list(range(1, 9))
    for name in ("best.pt", "latest.pt"):
        assert ckpt.load(tmp_path / "b" / name)["config"] == moved.to_json()


def test_nonfinite_loss_stops_and_keeps_the_last_checkpoint(tiny_dataset, tiny_train_config,
                                                           tmp_path):
    cfg = _cfg(tiny_train_config, max_steps=10).model_copy(update={"checkpoint_every": 2})
    cfg = cfg.model_copy(update={"eval": cfg.eval.model_copy(update={"val_every": 0})})
    calls = {"n": 0}

    def poisoned(model, batch, loss_cfg, gen, info):
        out = step_loss(model, batch, loss_cfg, gen, info)
        calls["n"] += 1
        if calls["n"] == 5:
            out = dict(out, loss=out["loss"] * float("nan"))
        return out

    with pytest.raises(TrainingError, match=r"at step 5\b.*step 4\)"):
        train(cfg, tiny_dataset, tmp_path / "run", progress=False, loss_fn=poisoned)
    state = ckpt.load(tmp_path / "run" / "latest.pt")
    assert state["step"] == 4
    assert all(math.isfinite(v) for v in state["model"]["log_inv_tau"].reshape(-1).tolist())
    assert [r["step"] for r in _log(tmp_path / "run")] == [1, 2, 3, 4]


def test_bad_config_refused_with_one_sentence(tiny_dataset, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TRAIN_TINY.read_text().replace("supervision: full", "supervision: weak"))
    p = subprocess.run([sys.executable, "-m", "cross.cli", "train", str(bad), "--data",
                        str(tiny_dataset), "--out", str(tmp_path / "run")],
                       capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "loss.supervision" in lines[0] and "weak_2dof" in lines[0]
    assert not (tmp_path / "run").exists()


def _first_batch(cfg, data, tmp_path):
    ds = train_dataset(cfg, data, tmp_path)
    return next(iter(train_loader(ds, cfg, 0, 1))).to(torch.device("cpu"))


@pytest.mark.parametrize("supervision,hidden", [("weak_3dof", slice(0, 3)),
                                                ("weak_2dof", slice(0, 2))])
def test_weak_step_never_reads_hidden_labels(tiny_dataset, tiny_train_config, tmp_path,
                                             supervision, hidden):
    torch.set_num_threads(1)
    cfg = tiny_train_config.model_copy(update={"loss": tiny_train_config.loss.model_copy(
        update={"supervision": supervision})})
    batch = _first_batch(cfg, tiny_dataset, tmp_path)
    assert torch.isfinite(batch.pose_init).all()
    model = build_model(cfg, torch.device("cpu"))
    ref = step_loss(model, batch, cfg.loss, torch.Generator().manual_seed(0), DistInfo())
    nan = batch.replace(pose_true=batch.pose_true.clone())
    nan.pose_true[:, hidden] = float("nan")
    out = step_loss(model, nan, cfg.loss, torch.Generator().manual_seed(0), DistInfo())
    assert torch.isfinite(out["loss"])
    assert out["loss"].item() == pytest.approx(ref["loss"].item(), rel=1e-6)
    out["loss"].backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


def test_shipped_train_configs_validate():
    from cross.train.config import config_from_json
    names = sorted(p.stem for p in (TRAIN_TINY.parent).glob("*.yaml"))
    assert names == sorted(["tiny", "tiny-fisheye", "paper-vigor", "paper-kitti", "vigor-ablation"] +
                           [f"{d}-{s}" for d in ("vigor", "kitti")
                            for s in ("full", "weak_2dof", "weak_3dof")])
    for name in names:
        cfg = load_train_config(TRAIN_TINY.parent / f"{name}.yaml")
        assert config_from_json(cfg.to_json(), name) == cfg
        if name == "vigor-ablation":   # vigor-full with the ablation keys at their defaults
            full = load_train_config(TRAIN_TINY.parent / "vigor-full.yaml")
            assert cfg.model_copy(update={"name": full.name}) == full
        elif name.startswith(("vigor-", "kitti-")):
            assert cfg.loss.supervision == name.split("-", 1)[1]
            orient = {s.orientation_noise_deg for s in cfg.eval.settings}
            want = {0, 180} if name.startswith("vigor") else {10, 180}
            if name.startswith("vigor") and "weak" in name:
                want |= {45}
            assert orient == want and {s.search for s in cfg.eval.settings} == {"c2f",
                                                                                "exhaustive"}
        if name.startswith("paper-"):
            assert cfg.model.backbone == "dinov2_vitl14" and cfg.model.num_nodes == 256
            h = cfg.loss.hypotheses
            assert h.n_xy ** 2 * h.n_yaw == 17 ** 3 and cfg.optim.warmup_steps == 500


def test_schedule_is_linear_warmup_then_cosine():
    assert ckpt.lr_at(0, 1e-4, 500, 10000) == pytest.approx(1e-4 / 500)
    assert ckpt.lr_at(499, 1e-4, 500, 10000) == pytest.approx(1e-4)
    assert ckpt.lr_at(500 + 9500 // 2, 1e-4, 500, 10000) == pytest.approx(5e-5)
    assert ckpt.lr_at(10000, 1e-4, 500, 10000) == pytest.approx(0.0, abs=1e-12)


def test_town_batches_hold_one_town_and_each_sample_once_an_epoch():
    """data.town_batches: every batch from one group, no sample twice in an epoch, a group's
    last partial batch dropped, the order a function of (seed, step), DDP slices the same."""
    from cross.train.data import StepBatchSampler
    groups = [0] * 10 + [1] * 7 + [2] * 3          # group 2 is smaller than a batch
    s = StepBatchSampler(len(groups), 4, seed=3, start=0, stop=8, groups=groups)
    assert s.per_epoch == 2 + 1
    for epoch in range(2):
        batches = [s.indices(epoch * s.per_epoch + k) for k in range(s.per_epoch)]
        for b in batches:
            assert len(b) == 4 and len({groups[i] for i in b}) == 1, b
        flat = [i for b in batches for i in b]
        assert len(set(flat)) == len(flat) == 12
    assert list(s) == list(StepBatchSampler(len(groups), 4, 3, 0, 8, groups=groups))
    assert list(s) != list(StepBatchSampler(len(groups), 4, 4, 0, 8, groups=groups))
    halves = [StepBatchSampler(len(groups), 4, 3, 0, 8, r, 2, groups) for r in (0, 1)]
    assert [a + b for a, b in zip(*halves)] == list(s)
    with pytest.raises(ValueError, match="every town"):
        StepBatchSampler(len(groups), 11, 3, 0, 1, groups=groups)


def test_town_batches_on_a_dataset(tiny_dataset, tiny_train_config, tmp_path):
    """The trainer's loader with data.town_batches: each batch's samples share a town."""
    cfg = tiny_train_config.model_copy(update={"data": tiny_train_config.data.model_copy(
        update={"town_batches": True})})
    cfg = cfg.model_copy(update={"optim": cfg.optim.model_copy(update={"batch_size": 2})})
    ds = train_dataset(cfg, tiny_dataset, tmp_path)
    for m in ds.metas[1::2]:   # the tiny train split is one town: label every other one another
        m["town_id"] = "other"
    towns = {m["sample_id"]: m["town_id"] for m in ds.metas}
    seen = set()
    for batch in train_loader(ds, cfg, 0, 6):
        assert len({towns[i] for i in batch.sample_id}) == 1
        seen |= {towns[i] for i in batch.sample_id}
    assert len(seen) == 2


def test_weight_average_follows_the_hand_computed_ema():
    from cross.train.ema import WeightAverage, warm_decay
    torch.manual_seed(0)
    net = torch.nn.Linear(3, 2)
    w0 = net.weight.detach().clone()
    avg = WeightAverage(net, decay=0.5)
    expected = w0.clone()
    for t in range(4):
        with torch.no_grad():
            net.weight.add_(1.0)
        avg.update(net, t)
        d = min(0.5, (1 + t) / (10 + t))
        expected = d * expected + (1 - d) * net.weight.detach()
        assert warm_decay(0.5, t) == d
    torch.testing.assert_close(avg.average.weight, expected)
    assert not torch.equal(avg.average.weight, net.weight)   # a copy, not the same tensor
    # a frozen parameter is left exactly as it is (no d x + (1 - d) x rounding)
    net.bias.requires_grad_(False)
    frozen = WeightAverage(net, decay=0.5)
    frozen.average.bias.data.fill_(7.0)
    frozen.update(net, 3)
    assert torch.equal(frozen.average.bias, torch.full_like(net.bias, 7.0))


def test_ema_run_saves_the_average_and_resumes_exactly(tiny_dataset, tiny_train_config, tmp_path):
    cfg = _cfg(tiny_train_config, max_steps=8, ema_decay=0.9)
    cfg = cfg.model_copy(update={"eval": cfg.eval.model_copy(update={"val_every": 0})})
    train(cfg, tiny_dataset, tmp_path / "a", progress=False)
    train(cfg, tiny_dataset, tmp_path / "b", max_steps=4, progress=False)
    train(cfg, tiny_dataset, tmp_path / "b", resume=True, progress=False)
    sa, sb = (ckpt.load(tmp_path / r / "latest.pt") for r in ("a", "b"))
    for key in ("model", ckpt.TRAIN_MODEL):
        for k in sa[key]:
            torch.testing.assert_close(sa[key][k], sb[key][k], rtol=1e-5, atol=1e-6)
    moved = [k for k in sa["model"] if sa["model"][k].is_floating_point()
             and not torch.equal(sa["model"][k], sa[ckpt.TRAIN_MODEL][k])]
    assert moved, "the average equals the trained weights"
    # without the average the same 8 steps train the same weights: the EMA never feeds back
    plain = _cfg(cfg, ema_decay=None)
    train(plain, tiny_dataset, tmp_path / "c", progress=False)
    sc = ckpt.load(tmp_path / "c" / "latest.pt")
    assert ckpt.TRAIN_MODEL not in sc
    for k in sc["model"]:
        torch.testing.assert_close(sc["model"][k], sa[ckpt.TRAIN_MODEL][k], rtol=1e-5, atol=1e-6)
