"""Procedural towns: roads, parcels, buildings, trees, terrain and physics-settled vehicles."""

from simworld.assets import Assets, load_assets
from simworld.town.build import Town, build_town, differing_transients, draw_transients
from simworld.town.config import TownConfig
from simworld.town.styles import STYLES, Style

__all__ = ["Assets", "load_assets", "Town", "TownConfig", "build_town", "draw_transients", "differing_transients", "STYLES", "Style"]
