"""`TownConfig.palette_jitter`: each town's own colours, drawn around its style's.

Every colour of the style (walls, roofs, grass, road, developed ground) and every tree kind's
crown colour is multiplied channel by channel by a gain drawn uniformly from [1 - a, 1 + a]
(then clipped to [0, 1]), one draw per colour and town from a stream of its own, so the town's
geometry, vehicles and textures' noise are those of the same town without the jitter. Domain
randomisation of appearance: towns of one style no longer share one palette, while the ground
and the satellite views of a town still see the same colours (they are one scene).
"""

from __future__ import annotations

import numpy as np

from simworld.assets import Style, TreeKind

_STREAM = 0xC0105   # the SeedSequence key of this stream (build_town's others use 0x70A1)


def _gain(c, rng: np.random.Generator, amount: float) -> tuple[float, float, float]:
    g = rng.uniform(1.0 - amount, 1.0 + amount, 3)
    return tuple(float(v) for v in np.clip(np.asarray(c, float) * g, 0.0, 1.0))


def jittered_palette(style: Style, trees: dict[str, TreeKind], amount: float,
                     seed: int) -> tuple[Style, dict[str, TreeKind]]:
    """The style and tree kinds with their colours jittered by `amount` for town seed `seed`
    (amount 0: returned unchanged). Draw order: walls, roofs, grass, road, developed, then the
    tree kinds by name."""
    if amount <= 0:
        return style, trees
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _STREAM]))
    walls = tuple(_gain(c, rng, amount) for c in style.wall_palette)
    roofs = tuple(_gain(c, rng, amount) for c in style.roof_palette)
    style = style.model_copy(update={
        "wall_palette": walls, "roof_palette": roofs,
        "grass_rgb": _gain(style.grass_rgb, rng, amount),
        "road_rgb": _gain(style.road_rgb, rng, amount),
        "developed_rgb": _gain(style.developed_rgb, rng, amount)})
    trees = {name: trees[name].model_copy(update={"rgb": _gain(trees[name].rgb, rng, amount)})
             for name in sorted(trees)}
    return style, trees
