"""The style table: what makes a suburb, a downtown and a village differ.

Ranges are (low, high) drawn uniformly unless said otherwise; colours are linear RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Style:
    name: str
    layout: str                        # 'grid' or 'radial'
    block_m: tuple[float, float]       # grid spacing between street centre lines
    jitter_m: float                    # node jitter of the grid
    local_width_m: tuple[float, float]
    main_width_m: float                # arterials / ring roads; >= 11 gets parking lanes
    p_main: float                      # share of grid lines that are arterials
    p_remove: float                    # share of local edges removed (T-junctions, dead ends)
    n_culdesac: float                  # cul-de-sac stubs per 10^4 m^2
    sidewalk_m: float                  # 0 = none (village lanes)
    parcel_m2: tuple[float, float]     # target parcel area
    setback_m: tuple[float, float]
    floors: tuple[int, int]
    floor_m: float
    p_pitched: float
    coverage: tuple[float, float]      # building footprint / parcel area
    p_park: float                      # parcels turned into parks
    p_parking: float                   # parcels turned into parking lots
    paved_lots: bool                   # parcels paved (developed) rather than grass
    street_tree_m: float               # spacing of street trees (0 = none)
    park_tree_m2: float                # park area per tree
    yard_tree_p: float                 # chance a parcel has a yard tree
    conifer_p: float
    wall_palette: tuple[RGB, ...]
    roof_palette: tuple[RGB, ...]
    grass_rgb: RGB
    road_rgb: RGB
    developed_rgb: RGB


STYLES: dict[str, Style] = {
    "suburb": Style(
        name="suburb", layout="grid", block_m=(62.0, 90.0), jitter_m=5.0,
        local_width_m=(7.0, 8.0), main_width_m=12.0, p_main=0.2, p_remove=0.12, n_culdesac=0.25,
        sidewalk_m=1.8, parcel_m2=(450.0, 750.0), setback_m=(3.5, 5.5), floors=(1, 2),
        floor_m=3.0, p_pitched=0.8, coverage=(0.22, 0.35), p_park=0.08, p_parking=0.04,
        paved_lots=False, street_tree_m=14.0, park_tree_m2=120.0, yard_tree_p=0.55, conifer_p=0.2,
        wall_palette=((0.85, 0.80, 0.70), (0.75, 0.82, 0.86), (0.90, 0.88, 0.82), (0.80, 0.70, 0.60),
                      (0.70, 0.78, 0.70)),
        roof_palette=((0.35, 0.20, 0.15), (0.25, 0.25, 0.28), (0.45, 0.30, 0.22), (0.30, 0.32, 0.36)),
        grass_rgb=(0.36, 0.56, 0.26), road_rgb=(0.36, 0.36, 0.37), developed_rgb=(0.62, 0.60, 0.57)),
    "downtown": Style(
        name="downtown", layout="grid", block_m=(48.0, 66.0), jitter_m=2.5,
        local_width_m=(11.0, 12.5), main_width_m=15.0, p_main=0.35, p_remove=0.05, n_culdesac=0.0,
        sidewalk_m=3.5, parcel_m2=(260.0, 650.0), setback_m=(0.8, 1.5), floors=(3, 14),
        floor_m=3.3, p_pitched=0.05, coverage=(0.55, 0.85), p_park=0.06, p_parking=0.08,
        paved_lots=True, street_tree_m=11.0, park_tree_m2=90.0, yard_tree_p=0.0, conifer_p=0.0,
        wall_palette=((0.60, 0.62, 0.65), (0.72, 0.68, 0.60), (0.45, 0.50, 0.58), (0.80, 0.78, 0.74),
                      (0.55, 0.42, 0.35)),
        roof_palette=((0.26, 0.26, 0.28), (0.78, 0.77, 0.72), (0.48, 0.36, 0.30), (0.36, 0.45, 0.33),
                      (0.55, 0.58, 0.62)),
        grass_rgb=(0.34, 0.53, 0.24), road_rgb=(0.32, 0.32, 0.33), developed_rgb=(0.58, 0.57, 0.55)),
    "village": Style(
        name="village", layout="radial", block_m=(70.0, 100.0), jitter_m=0.0,
        local_width_m=(5.0, 6.0), main_width_m=7.5, p_main=0.0, p_remove=0.2, n_culdesac=0.15,
        sidewalk_m=0.0, parcel_m2=(500.0, 1100.0), setback_m=(2.0, 3.5), floors=(1, 2),
        floor_m=2.8, p_pitched=0.95, coverage=(0.15, 0.28), p_park=0.15, p_parking=0.03,
        paved_lots=False, street_tree_m=18.0, park_tree_m2=70.0, yard_tree_p=0.8, conifer_p=0.35,
        wall_palette=((0.92, 0.88, 0.78), (0.78, 0.55, 0.42), (0.85, 0.82, 0.70), (0.70, 0.62, 0.52)),
        roof_palette=((0.60, 0.28, 0.18), (0.50, 0.22, 0.15), (0.35, 0.30, 0.28)),
        grass_rgb=(0.40, 0.58, 0.24), road_rgb=(0.42, 0.40, 0.38), developed_rgb=(0.66, 0.62, 0.55)),
}
