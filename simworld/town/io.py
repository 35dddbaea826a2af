"""town.json and the settled MJCF beside a town's scene.usdc (atomic writes)."""

from __future__ import annotations

import json
from pathlib import Path

from simworld.dataset.io import atomic_write_text
from simworld.usd import scene_usd_bytes


def write_town_json(town, path) -> Path:
    """town.layout as compact, key-order-stable JSON."""
    return atomic_write_text(Path(path), town_json_bytes(town).decode("utf-8"))


def write_mjcf(town, path) -> Path:
    """The settled MuJoCo model (spec.to_xml()), e.g. towns/TOWN_ID/vehicles.xml."""
    return atomic_write_text(Path(path), town.mjcf)


MJCF_NAME = "vehicles.mjcf.xml"


def town_json_bytes(town) -> bytes:
    return (json.dumps(town.layout, separators=(",", ":")) + "\n").encode("utf-8")


def town_files(town) -> dict[str, bytes]:
    """{file name: bytes} of a town's folder: scene.usdc, town.json and the settled MJCF."""
    return {"scene.usdc": scene_usd_bytes(town.scene), "town.json": town_json_bytes(town),
            MJCF_NAME: town.mjcf.encode("utf-8")}
