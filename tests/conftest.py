"""Shared fixtures. The rendered tiny dataset is generated once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "scenarios" / "tiny.yaml"


@pytest.fixture(scope="session")
def tiny_scenario_path() -> Path:
    return TINY


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    """scenarios/tiny.yaml generated with one worker (the reference bytes)."""
    from simworld.generate import generate
    out = tmp_path_factory.mktemp("tiny") / "ds"
    generate(TINY, out, workers=1, progress=False)
    return out


TRAIN_TINY = ROOT / "scenarios" / "train" / "tiny.yaml"


@pytest.fixture(scope="session")
def tiny_train_config():
    """scenarios/train/tiny.yaml as a TrainConfig."""
    from cross.train.config import load_train_config
    return load_train_config(TRAIN_TINY)


@pytest.fixture(scope="session")
def tiny_run(tiny_dataset, tiny_train_config, tmp_path_factory) -> Path:
    """The tiny config trained for 12 steps on the tiny dataset (a finished run folder)."""
    from cross.train.trainer import train
    out = tmp_path_factory.mktemp("tiny_run") / "run"
    cfg = tiny_train_config.model_copy(update={"optim": tiny_train_config.optim.model_copy(
        update={"max_steps": 12})})
    train(cfg, tiny_dataset, out, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_pinhole_dataset(tmp_path_factory) -> Path:
    """scenarios/tiny-pinhole.yaml: front pinhole camera on drives (the kitti-like setting)."""
    from simworld.generate import generate
    out = tmp_path_factory.mktemp("tiny_pinhole") / "ds"
    generate(ROOT / "scenarios" / "tiny-pinhole.yaml", out, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_fisheye_dataset(tmp_path_factory) -> Path:
    """scenarios/tiny-fisheye.yaml: a 190-degree equidistant fisheye (the fourth camera)."""
    from simworld.generate import generate
    out = tmp_path_factory.mktemp("tiny_fisheye") / "ds"
    generate(ROOT / "scenarios" / "tiny-fisheye.yaml", out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def ray_cluster():
    """A fresh local Ray cluster with the machine's 2 CPUs (address="local": never an existing
    one), for the tests of the Ray executors; skipped without Ray."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=128 * 1024 ** 2, configure_logging=False)
    yield ray
    ray.shutdown()
