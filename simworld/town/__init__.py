"""Procedural towns: roads, parcels, buildings, trees, terrain and physics-settled vehicles."""

from .build import Town, build_town, differing_transients, draw_transients
from .config import TownConfig
from .styles import STYLES, Style

__all__ = ["Town", "TownConfig", "build_town", "draw_transients", "differing_transients", "STYLES", "Style"]
