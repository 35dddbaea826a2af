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
