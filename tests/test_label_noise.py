"""data.yaw_label_noise_deg: a fixed Gaussian offset of the 2-DoF weak yaw label per (seed,
sample id), applied by the trainer, refused for the other supervisions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from simworld.config import ConfigError
from simworld.dataset.streams import sample_key
from simworld.geometry import EquirectCamera

from cross.data.batch import Batch
from cross.train.config import load_train_config
from cross.train.label_noise import YAW_LABEL_STREAM, noisy_yaw_labels, yaw_label_offset_rad

from conftest import TRAIN_TINY


def _batch(ids, yaws):
    pose = torch.tensor([[float(i), -float(i), y] for i, y in enumerate(yaws)], dtype=torch.float32)
    return Batch(ground=torch.zeros(len(ids), 3, 8, 16), ground_camera=EquirectCamera(16, 8),
                 sample_id=list(ids), pose_true=pose, pose_init=pose + 1.0)


def test_offset_is_the_keyed_gaussian_draw():
    # by hand: SeedSequence([seed, sample_key(id), stream]) -> one standard normal, in degrees
    rng = np.random.default_rng(np.random.SeedSequence([3, sample_key("s-1"), YAW_LABEL_STREAM]))
    want = math.radians(rng.standard_normal() * 7.0)
    assert yaw_label_offset_rad(3, "s-1", 7.0) == want
    assert yaw_label_offset_rad(3, "s-1", 0.0) == 0.0
    assert yaw_label_offset_rad(4, "s-1", 7.0) != want      # another seed, another draw
    # sigma scales one fixed draw: the noise levels of a sweep are nested
    assert yaw_label_offset_rad(3, "s-1", 14.0) == pytest.approx(2 * want)
    offs = np.degrees([yaw_label_offset_rad(0, f"id{i}", 10.0) for i in range(4000)])
    assert abs(offs.mean()) < 0.5 and offs.std() == pytest.approx(10.0, rel=0.05)


def test_noisy_labels_per_sample_not_per_position():
    ids = ["a", "b", "c", "d"]
    yaws = [0.1, -2.0, 3.1, -3.1]
    b = _batch(ids, yaws)
    n1, n2 = noisy_yaw_labels(b, 5, 20.0), noisy_yaw_labels(b, 5, 20.0)
    assert torch.equal(n1.pose_true, n2.pose_true)               # deterministic
    assert torch.equal(n1.pose_true[:, :2], b.pose_true[:, :2])  # x, y untouched
    assert torch.equal(n1.pose_init, b.pose_init) and n1.sample_id == ids
    assert torch.equal(b.pose_true[:, 2], torch.tensor(yaws))        # input not modified
    for i, sid in enumerate(ids):
        want = math.remainder(yaws[i] + yaw_label_offset_rad(5, sid, 20.0), 2 * math.pi)
        assert float(n1.pose_true[i, 2]) == pytest.approx(want, abs=1e-6)
        assert -math.pi < float(n1.pose_true[i, 2]) <= math.pi
    perm = [2, 0, 3, 1]                                   # batch order does not matter
    p = noisy_yaw_labels(_batch([ids[i] for i in perm], [yaws[i] for i in perm]), 5, 20.0)
    assert torch.allclose(p.pose_true[:, 2], n1.pose_true[perm, 2])
    assert noisy_yaw_labels(b, 5, 0.0) is b


@pytest.mark.parametrize("sup", ["full", "weak_3dof"])
def test_label_noise_only_for_weak_2dof(sup):
    with pytest.raises(ConfigError, match="yaw_label_noise_deg.*weak_2dof") as e:
        load_train_config(TRAIN_TINY, {"loss.supervision": sup, "data.yaw_label_noise_deg": 5})
    assert str(e.value).startswith(str(TRAIN_TINY))
    cfg = load_train_config(TRAIN_TINY, {"loss.supervision": "weak_2dof",
                                         "data.yaw_label_noise_deg": 5})
    assert cfg.data.yaw_label_noise_deg == 5


def test_trainer_feeds_the_noisy_yaw_to_the_loss(tiny_dataset, tmp_path):
    from cross.train.distributed import step_loss
    from cross.train.trainer import train
    seen = {}

    def capture(tag):
        def fn(model, batch, cfg, gen, info):
            seen.setdefault(tag, []).append((list(batch.sample_id),
                                             batch.pose_true[:, 2].clone()))
            return step_loss(model, batch, cfg, gen, info)
        return fn

    for tag, sigma in (("clean", 0.0), ("noisy", 15.0)):
        cfg = load_train_config(TRAIN_TINY, {
            "loss.supervision": "weak_2dof", "data.yaw_label_noise_deg": sigma,
            "optim.max_steps": 2, "eval.val_every": 0, "eval.val_max_samples": 1,
            "data.cache_dir": str(tmp_path / "cache")})
        train(cfg, tiny_dataset, tmp_path / tag, progress=False, loss_fn=capture(tag))
    assert len(seen["clean"]) == len(seen["noisy"]) == 2
    for (ids, clean), (ids2, noisy) in zip(seen["clean"], seen["noisy"]):
        assert ids == ids2                              # same batch order
        want = torch.tensor([yaw_label_offset_rad(0, s, 15.0) for s in ids], dtype=torch.float64)
        diff = torch.remainder(noisy.double() - clean.double() + math.pi, 2 * math.pi) - math.pi
        assert torch.allclose(diff, want, atol=1e-5)
        assert (diff.abs() > 1e-4).all()
