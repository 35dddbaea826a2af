"""Where the repository's data folders are (a source checkout or an editable install)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]   # the repository
SCENARIOS_DIR = ROOT / "scenarios"
ASSETS_DIR = ROOT / "assets"
