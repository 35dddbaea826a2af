"""The style table: what makes a suburb, a downtown and a village differ.

The styles are data: one file per style under assets/styles/ (schema `Style` in
simworld/assets.py); `STYLES` holds the shipped ones. A town's style comes from
`assets.load_assets(config.assets_dir).styles[config.style]`, which also sees an extra folder.
"""

from __future__ import annotations

from simworld.assets import RGB, Style, shipped

STYLES: dict[str, Style] = shipped().styles

__all__ = ["RGB", "STYLES", "Style"]
