"""Town assets as data: the files under the repository's assets/ folder, their strict schemas,
and loading them (the shipped folder plus, optionally, one extra folder of the user's).

    assets/styles/<name>.yaml      one town style (`Style`: every field, no defaults)
    assets/vehicles/<name>.yaml    one vehicle model (`VehicleModel`: procedural shape or a mesh)
    assets/trees/<name>.yaml       one tree kind (`TreeKind`), mixed per style by `tree_mix`
    assets/palettes/cars.yaml      the car paint colours (`CarPalette`)
    assets/textures.yaml           the procedural texture recipes (`TextureRecipes`)

Every file is read with `simworld.config.load_yaml` and validated with a `StrictModel`: unknown
keys, wrong types, duplicate keys and non-finite numbers are one `ConfigError` naming the file
and key. A file's `name` is its file name without `.yaml` (it may be written, then it must
match). Names are listed in sorted file-name order (the order of the vehicle models and so of
their draws); an extra folder (TownConfig.assets_dir) adds styles/, vehicles/ and trees/ files
after the shipped ones, and a name both folders define is refused.

The shipped folder is found beside the package (like scenarios/, simworld/api.py), which holds
for a source checkout and an editable install.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from simworld.config import ConfigError, StrictModel, load_yaml, validate
from simworld.paths import ASSETS_DIR

NAME_PATTERN = r"^[A-Za-z0-9_-]+$"
KINDS = ("styles", "vehicles", "trees")        # the folders an extra asset folder may hold

# Nested numbers (inside tuples and mappings) are strict and finite here: StrictModel's own
# check covers only fields typed float / int or flat tuples of them.
Unit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1.0)]
Pixel = Annotated[int, Field(strict=True, ge=0, le=255)]
Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
RGB = tuple[Unit, Unit, Unit]
Range = tuple[float, float]


def _ranges_ordered(model: StrictModel) -> StrictModel:
    for name, field in type(model).model_fields.items():
        if field.annotation in (Range, tuple[int, int]):
            lo, hi = getattr(model, name)
            if lo > hi:
                raise ValueError(f"'{name}' is [{lo}, {hi}]: expected low <= high")
    return model


class Style(StrictModel):
    """One town style: what makes a suburb, a downtown and a village differ. Ranges are
    (low, high) drawn uniformly unless said otherwise; colours are linear RGB in [0, 1]."""
    name: str = Field(pattern=NAME_PATTERN)
    layout: Literal["grid", "radial"]
    block_m: Range                                 # grid spacing between street centre lines
    jitter_m: float = Field(ge=0.0)                 # node jitter of the grid
    local_width_m: Range
    main_width_m: float = Field(gt=0.0)            # arterials / ring roads; >= 11 gets parking lanes
    p_main: float = Field(ge=0.0, le=1.0)          # share of grid lines that are arterials
    p_remove: float = Field(ge=0.0, le=1.0)        # share of local edges removed (T-junctions, dead ends)
    n_culdesac: float = Field(ge=0.0)              # cul-de-sac stubs per 10^4 m^2
    sidewalk_m: float = Field(ge=0.0)              # 0 = none (village lanes)
    parcel_m2: Range                               # target parcel area
    setback_m: Range
    floors: tuple[int, int]
    floor_m: float = Field(gt=0.0)
    p_pitched: float = Field(ge=0.0, le=1.0)
    coverage: Range                                # building footprint / parcel area
    p_park: float = Field(ge=0.0, le=1.0)          # parcels turned into parks
    p_parking: float = Field(ge=0.0, le=1.0)       # parcels turned into parking lots
    paved_lots: bool                               # parcels paved (developed) rather than grass
    street_tree_m: float = Field(ge=0.0)           # spacing of street trees (0 = none)
    park_tree_m2: float = Field(gt=0.0)            # park area per tree
    yard_tree_p: float = Field(ge=0.0, le=1.0)     # chance a parcel has a yard tree
    # share of each tree kind (assets/trees/<kind>.yaml), summing to 1; one uniform draw per
    # tree picks the first kind whose running share exceeds it, so the order matters
    tree_mix: dict[str, Unit] = Field(min_length=1)
    wall_palette: tuple[RGB, ...] = Field(min_length=1)
    roof_palette: tuple[RGB, ...] = Field(min_length=1)
    grass_rgb: RGB
    road_rgb: RGB
    developed_rgb: RGB
    # chance a building fills its parcel's setback outline (city blocks) instead of a rectangle
    outline_p: float = Field(ge=0.0, le=1.0)
    # (long, short) metres: the largest rectangular footprint (houses); null = no cap
    max_footprint_m: tuple[Num, Num] | None
    # facade windows: tall (houses) or wide (offices); every third facade has the other kind
    tall_windows: bool

    @model_validator(mode="after")
    def _consistent(self):
        _ranges_ordered(self)
        total = sum(self.tree_mix.values())
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"'tree_mix' shares sum to {total}, expected 1")
        return self


class ProceduralCar(StrictModel):
    """A box car (vehicles.CarModel): body box, glass cabin, four wheels; metres."""
    length: float = Field(gt=0.5, le=20.0)
    width: float = Field(gt=0.5, le=5.0)
    body_z: Range                                  # body box bottom, top
    cabin_len: float = Field(gt=0.0)
    cabin_top: float = Field(gt=0.0, le=6.0)
    wheel_r: float = Field(gt=0.05, le=1.0)

    @model_validator(mode="after")
    def _consistent(self):
        _ranges_ordered(self)
        if self.cabin_top <= self.body_z[1]:
            raise ValueError(f"'cabin_top' {self.cabin_top} must lie above 'body_z' top {self.body_z[1]}")
        return self


Axis = Literal["+x", "-x", "+y", "-y", "+z", "-z"]


class MeshCar(StrictModel):
    """A user-supplied mesh (OBJ, glTF / GLB, or anything trimesh reads). `file` is relative
    to the YAML file; the mesh is scaled, turned so `forward` becomes +x and `up` +z, and
    moved so its footprint centre sits at the origin with its lowest point at z = 0."""
    file: str = Field(min_length=1)
    scale: float = Field(1.0, gt=0.0, le=1000.0)
    up: Axis = "+z"
    forward: Axis = "+x"
    collision: Literal["box", "hull"] = "box"      # bounding box or convex hull under physics

    @model_validator(mode="after")
    def _axes(self):
        if self.up[1] == self.forward[1]:
            raise ValueError(f"'up' {self.up} and 'forward' {self.forward} must be different axes")
        return self


class VehicleModel(StrictModel):
    """One vehicle model: exactly one of `procedural` / `mesh`; `weight` is its relative share
    of the vehicle slots (the town's weights are normalised to sum to 1)."""
    name: str = Field(pattern=NAME_PATTERN)
    semantic_class: Literal["vehicle"] = Field("vehicle", alias="class")
    weight: float = Field(gt=0.0, le=1000.0)
    procedural: ProceduralCar | None = None
    mesh: MeshCar | None = None

    @model_validator(mode="after")
    def _one_shape(self):
        if (self.procedural is None) == (self.mesh is None):
            raise ValueError("give exactly one of 'procedural' and 'mesh'")
        return self


class TreeKind(StrictModel):
    """One tree kind: a hexagonal trunk and a low-poly crown; metres."""
    name: str = Field(pattern=NAME_PATTERN)
    crown: Literal["icosahedron", "cone"]          # broadleaf (lumpy, squashed) or conifer
    crown_r_m: Range                               # crown radius of street trees
    crown_r_big_m: Range                           # crown radius of park and yard trees
    crown_scale: float = Field(gt=0.0, le=2.0)     # times the drawn crown radius
    crown_h_per_r: Range                           # vertical crown extent / crown radius
    trunk_r_m: Range
    trunk_h_m: Range                               # trunk above vegetation.CROWN_CLEARANCE_M
    rgb: RGB

    @model_validator(mode="after")
    def _consistent(self):
        return _ranges_ordered(self)


class CarPalette(StrictModel):
    """The paint colours a vehicle slot draws from (texture car_<index>)."""
    colours: tuple[RGB, ...] = Field(min_length=1)


Window = tuple[Pixel, Pixel, Pixel, Pixel]


class FacadeRecipe(StrictModel):
    """One bay by one floor, 64 px square (textures.facade_texture)."""
    window_rgb: RGB
    wall_noise: float = Field(ge=0.0, le=1.0)      # std of the wall's per-pixel noise
    tall_window_px: Window                         # rows r0, r1, columns c0, c1 (houses)
    wide_window_px: Window                         # the same for offices
    frame_px: int = Field(ge=0, le=8)
    frame_shade: float = Field(ge=0.0, le=2.0)     # frame colour = wall x this
    mullion_shade: float = Field(ge=0.0, le=2.0)
    glass_gradient: Range                          # brightness from the window's top to bottom


class TextureRecipes(StrictModel):
    facade: FacadeRecipe
    grass_noise: float = Field(ge=0.0, le=1.0)     # relative amplitude of the grass noise
    road_noise: float = Field(ge=0.0, le=1.0)      # asphalt
    paving_noise: float = Field(ge=0.0, le=1.0)
    paving_joint_shade: float = Field(ge=0.0, le=2.0)
    car_glass_rgb8: tuple[Pixel, Pixel, Pixel]
    car_tyre_rgb8: tuple[Pixel, Pixel, Pixel]


SCHEMAS = {"styles": Style, "vehicles": VehicleModel, "trees": TreeKind}


@dataclass(frozen=True)
class Assets:
    """Everything the town builder reads from asset files; mappings in listing order."""
    styles: dict[str, Style]
    vehicles: dict[str, VehicleModel]
    trees: dict[str, TreeKind]
    car_colours: tuple[tuple[float, float, float], ...]
    textures: TextureRecipes
    files: dict[tuple[str, str], Path]             # (kind, name) -> the file that defines it
    folders: tuple[Path, ...]


def _read(kind: str, path: Path):
    data = load_yaml(path)
    if isinstance(data, dict):
        if "name" not in data:
            data = {"name": path.stem, **data}
        elif data["name"] != path.stem:
            raise ConfigError(f"{path}: 'name' is {data['name']!r}, expected {path.stem!r} "
                              f"(a file's name is its file name).")
        mesh = data.get("mesh")
        if kind == "vehicles" and isinstance(mesh, dict) and isinstance(mesh.get("file"), str):
            f = Path(mesh["file"])
            f = f if f.is_absolute() else path.parent / f
            if not f.is_file():
                raise ConfigError(f"{path}: 'mesh.file' is {mesh['file']!r}: no such file "
                                  f"({f}).")
            data["mesh"] = {**mesh, "file": str(f.resolve())}
    return validate(SCHEMAS[kind], data, str(path))


def _listing(folder: Path, kind: str) -> list[Path]:
    d = folder / kind
    return sorted(d.glob("*.yaml")) if d.is_dir() else []


def _stamp(folder: Path) -> tuple:
    """What the cache keys on: every asset file's name, size and modification time."""
    files = [p for kind in KINDS for p in _listing(folder, kind)]
    files += [folder / "palettes" / "cars.yaml", folder / "textures.yaml"]
    return tuple((str(p), st.st_size, st.st_mtime_ns) for p in files
                 if p.is_file() and (st := p.stat()))


def load_assets(extra: str | Path | None = None) -> Assets:
    """The shipped assets, plus the styles / vehicles / trees of the folder `extra` (relative
    paths from the working directory). ConfigError on any bad file or clash of names."""
    folders = [ASSETS_DIR.resolve()]
    if extra is not None:
        e = Path(extra).expanduser().resolve()
        if not e.is_dir():
            raise ConfigError(f"assets_dir {extra}: no such folder.")
        if not any((e / k).is_dir() for k in KINDS):
            raise ConfigError(f"assets_dir {extra}: holds none of the folders "
                              f"{', '.join(k + '/' for k in KINDS)}.")
        if e != folders[0]:
            folders.append(e)
    return _load(tuple(str(f) for f in folders), tuple(_stamp(f) for f in map(Path, folders)))


@functools.lru_cache(maxsize=32)
def _load(folders: tuple[str, ...], stamps: tuple) -> Assets:
    root = Path(folders[0])
    if not root.is_dir():
        raise ConfigError(f"{root}: the shipped assets folder is missing (is this a source "
                          f"checkout or an editable install?).")
    found: dict[str, dict] = {k: {} for k in KINDS}
    files: dict[tuple[str, str], Path] = {}
    for folder in map(Path, folders):
        for kind in KINDS:
            for path in _listing(folder, kind):
                item = _read(kind, path)
                if item.name in found[kind]:
                    raise ConfigError(f"{path}: {kind[:-1]} {item.name!r} is already defined by "
                                      f"{files[(kind, item.name)]}; choose another name.")
                found[kind][item.name] = item
                files[(kind, item.name)] = path
    for kind in KINDS:
        if not found[kind]:
            raise ConfigError(f"{root / kind}: no {kind} files (*.yaml) found.")
    palette_file, textures_file = root / "palettes" / "cars.yaml", root / "textures.yaml"
    palette = validate(CarPalette, load_yaml(palette_file), str(palette_file))
    textures = validate(TextureRecipes, load_yaml(textures_file), str(textures_file))
    for name, style in found["styles"].items():
        for kind in style.tree_mix:
            if kind not in found["trees"]:
                raise ConfigError(f"{files[('styles', name)]}: 'tree_mix.{kind}': no tree kind "
                                  f"{kind!r}; there are {', '.join(found['trees'])}.")
    return Assets(found["styles"], found["vehicles"], found["trees"], palette.colours, textures,
                  files, tuple(map(Path, folders)))


def require(assets: Assets, kind: str, name: str, key: str):
    """assets.<kind>[name], or a ConfigError-ready sentence naming `key` and what exists."""
    table = getattr(assets, kind)
    if name not in table:
        where = " or ".join(str(f / kind) for f in assets.folders)
        raise ConfigError(f"'{key}' is {name!r}: no {kind[:-1]} file {name}.yaml in {where}; "
                          f"there are {', '.join(table)}")
    return table[name]


def normalised(weights) -> tuple[float, ...]:
    total = math.fsum(weights)
    return tuple(w / total for w in weights)


@functools.lru_cache(maxsize=1)
def shipped() -> Assets:
    """The repository's assets/ alone (module constants such as STYLES read it)."""
    return load_assets(None)
