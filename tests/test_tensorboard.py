"""TensorBoard logging: the scalars of train_log.jsonl land in RUN/tb as real event files."""

from __future__ import annotations

import json

import pytest


def test_tensorboard_scalars_match_train_log(tiny_dataset, tiny_train_config, tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from cross.train.trainer import train
    cfg = tiny_train_config.model_copy(update={
        "tensorboard": True,
        "optim": tiny_train_config.optim.model_copy(update={"max_steps": 3, "log_every": 1}),
        "eval": tiny_train_config.eval.model_copy(update={"val_every": 0})})
    run = tmp_path / "run"
    train(cfg, tiny_dataset, run, progress=False)
    log = [json.loads(l) for l in (run / "train_log.jsonl").read_text().splitlines()]
    acc = EventAccumulator(str(run / "tb"))
    acc.Reload()
    events = acc.Scalars("train/loss")
    assert [e.step for e in events] == [r["step"] for r in log]
    for e, r in zip(events, log):
        assert e.value == pytest.approx(r["loss"], rel=1e-6)
