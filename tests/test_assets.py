"""Town assets as data (assets/): every shipped file validates, bad files are one ConfigError
naming the file and key, and a style or a mesh vehicle added as a file shows up in a town."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from simworld.assets import SCHEMAS, CarPalette, TextureRecipes, load_assets, shipped
from simworld.classes import VEHICLE
from simworld.config import ConfigError, load_yaml, validate
from simworld.paths import ASSETS_DIR
from simworld.scenario import load_scenario
from simworld.town import STYLES, TownConfig, build_town, draw_transients
from simworld.town.vehicles import CAR_COLOURS, CAR_MODELS, MODEL_P, CarModel, MeshCarModel

SUBURB = ASSETS_DIR / "styles" / "suburb.yaml"


def _style_folder(tmp_path: Path, name: str, text: str) -> Path:
    (tmp_path / "styles").mkdir(exist_ok=True)
    (tmp_path / "styles" / f"{name}.yaml").write_text(text)
    return tmp_path


def test_every_shipped_file_loads():
    files = sorted(ASSETS_DIR.rglob("*.yaml"))
    assert {f.relative_to(ASSETS_DIR).parts[0] for f in files} == \
        {"styles", "vehicles", "trees", "palettes", "textures.yaml"}
    for f in files:
        kind = f.relative_to(ASSETS_DIR).parts[0]
        schema = SCHEMAS.get(kind) or {"palettes": CarPalette, "textures.yaml": TextureRecipes}[kind]
        data = load_yaml(f)
        if kind in SCHEMAS:
            assert data["name"] == f.stem
        validate(schema, data, str(f))
    a = shipped()
    assert sorted(a.styles) == sorted(STYLES) == ["downtown", "suburb", "village"]
    assert [m.name for m in CAR_MODELS] == list(a.vehicles) == ["compact", "sedan", "van"]
    assert all(isinstance(m, CarModel) for m in CAR_MODELS)
    assert MODEL_P == (0.35, 0.45, 0.20) and len(CAR_COLOURS) == 8
    assert set(a.trees) == {"broadleaf", "conifer"}
    # the special cases once written as `style.name == "downtown"` are style fields now
    assert [STYLES[s].outline_p for s in ("suburb", "downtown", "village")] == [0.0, 0.6, 0.0]
    assert STYLES["downtown"].max_footprint_m is None and not STYLES["downtown"].tall_windows
    assert STYLES["suburb"].max_footprint_m == (22.0, 13.0) and STYLES["village"].tall_windows


@pytest.mark.parametrize("edit, key", [
    (("p_park: 0.08", "p_park: 0.08\npark_kind: big"), "unknown key 'park_kind'"),
    (("p_park: 0.08", "p_park: lots"), "'p_park' is 'lots'"),
    (("floors: [1, 2]", "floors: [1, true]"), "'floors' is [1, True]"),
    (("grass_rgb: [0.36, 0.56, 0.26]", "grass_rgb: [0.36, .nan, 0.26]"), "'grass_rgb.1'"),
    (("jitter_m: 5.0", "jitter_m: 5.0\njitter_m: 4.0"), "key 'jitter_m' appears twice"),
    (("conifer: 0.2", "cedar: 0.2"), "'tree_mix.cedar': no tree kind 'cedar'"),
    (("name: suburb", "name: other"), "'name' is 'other'"),
])
def test_bad_style_file_is_one_sentence_naming_file_and_key(tmp_path, edit, key):
    text = SUBURB.read_text()
    assert edit[0] in text
    folder = _style_folder(tmp_path, "bad", text.replace(*edit).replace("name: suburb", "name: bad"))
    with pytest.raises(ConfigError) as e:
        load_assets(folder)
    msg = str(e.value)
    assert str(folder / "styles" / "bad.yaml") in msg and key in msg, msg
    assert msg.count(". ") == 0 and "\n" not in msg


def test_unknown_style_or_vehicle_names_what_exists(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\ntowns:\n  same_area:\n    - {style: metropolis, size_m: 80}\n"
                        "splits: {train: 1, val: 0, test_same: 0, test_cross: 0}\n")
    with pytest.raises(ConfigError) as e:
        load_scenario(scenario)
    msg = str(e.value)
    assert msg.startswith(f"{scenario}:") and "'style' is 'metropolis'" in msg
    assert "downtown, suburb, village" in msg
    with pytest.raises(ConfigError, match=r"'vehicles.1' is 'bus'.*compact, sedan, van"):
        validate(TownConfig, {"vehicles": ["van", "bus"]}, "town.yaml")
    with pytest.raises(ConfigError, match="no such folder"):
        validate(TownConfig, {"assets_dir": str(tmp_path / "nowhere")}, "town.yaml")
    folder = _style_folder(tmp_path, "suburb", SUBURB.read_text())
    with pytest.raises(ConfigError, match="already defined by"):
        load_assets(folder)


def test_unset_asset_keys_stay_out_of_dumps():
    # town ids and town.json of towns from before assets_dir / vehicles existed are unchanged
    d = TownConfig(style="village").model_dump(mode="json")
    assert "assets_dir" not in d and "vehicles" not in d
    assert TownConfig(vehicles=("van",)).model_dump()["vehicles"] == ("van",)


PASTEL = [(0.95, 0.70, 0.80), (0.70, 0.90, 0.95)]


def _pastel(tmp_path) -> Path:
    text = SUBURB.read_text().replace("name: suburb", "name: pastel")
    start, end = text.index("wall_palette:"), text.index("roof_palette:")
    walls = "wall_palette:\n" + "".join(f"  - [{r}, {g}, {b}]\n" for r, g, b in PASTEL)
    text = text[:start] + walls + text[end:]
    text = text.replace("p_park: 0.08", "p_park: 0.0").replace("yard_tree_p: 0.55", "yard_tree_p: 1.0")
    text = text.replace("conifer: 0.2", "conifer: 1.0").replace("broadleaf: 0.8", "broadleaf: 0.0")
    return _style_folder(tmp_path, "pastel", text)


def test_new_style_file_makes_a_town_of_that_style(tmp_path):
    folder = _pastel(tmp_path)
    cfg = TownConfig(style="pastel", size_m=80, assets_dir=str(folder))
    town = build_town(cfg, 1)
    assert town.style.name == "pastel" and town.town_id.startswith("pastel_1_")
    assert town.layout["config"]["assets_dir"] == str(folder)
    buildings = [o for o in town.scene.objects if o.name.startswith("building_")]
    assert buildings and {o.rgb for o in buildings} <= set(PASTEL)
    assert sorted(k for k in town.scene.textures if k.startswith("facade_")) == ["facade_0", "facade_1"]
    assert not any(p.use == "park" for p in town.parcels)
    assert town.trees and all(t.conifer and t.kind == "conifer" for t in town.trees)
    again = build_town(cfg, 1)
    assert json.dumps(again.layout) == json.dumps(town.layout)
    suburb = build_town(TownConfig(style="suburb", size_m=80), 1)
    assert {o.rgb for o in suburb.scene.objects if o.name.startswith("building_")}.isdisjoint(PASTEL)


def _scenario_with_own_assets(tmp_path) -> Path:
    """A scenario whose town names the pastel style of its own folder `mine/`, relatively."""
    (tmp_path / "mine").mkdir()
    _pastel(tmp_path / "mine")
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\ntowns:\n  same_area:\n"
                        "    - {style: pastel, size_m: 80, assets_dir: mine}\n"
                        "splits: {train: 1, val: 0, test_same: 0, test_cross: 0}\n")
    return scenario


def test_scenario_assets_dir_is_relative_to_the_scenario(tmp_path, monkeypatch):
    scenario = _scenario_with_own_assets(tmp_path)
    monkeypatch.chdir(ASSETS_DIR)
    town = load_scenario(scenario).towns.same_area[0]
    assert town.assets_dir == str(tmp_path / "mine") and town.style == "pastel"


def _boxcar_obj(path: Path) -> None:
    """A box with a cabin, written y up and facing -z (glTF's convention): 4.2 m long,
    1.8 m wide, 1.3 m high above its lowest point; the cabin sits towards the back (+z)."""
    body = trimesh.creation.box(extents=(1.8, 0.9, 4.2))
    body.apply_translation((0.0, 0.25 + 0.45, 0.0))
    cabin = trimesh.creation.box(extents=(1.6, 0.4, 2.0))
    cabin.apply_translation((0.0, 1.15 + 0.2, 0.5))
    trimesh.util.concatenate([body, cabin]).export(path)


def _mesh_folder(tmp_path: Path, collision: str, ext: str = "obj") -> Path:
    (tmp_path / "vehicles").mkdir()
    _boxcar_obj(tmp_path / "vehicles" / "boxcar.obj")
    if ext != "obj":    # the same mesh as glTF binary
        trimesh.load(tmp_path / "vehicles" / "boxcar.obj", force="mesh").export(
            tmp_path / "vehicles" / f"boxcar.{ext}")
    (tmp_path / "vehicles" / "boxcar.yaml").write_text(
        "class: vehicle\nweight: 0.5\n"
        f"mesh: {{file: boxcar.{ext}, scale: 1.0, up: +y, forward: -z, collision: {collision}}}\n")
    return tmp_path


@pytest.mark.parametrize("collision, ext", [("box", "obj"), ("hull", "glb")])
def test_mesh_vehicle_is_placed_labelled_and_settled(tmp_path, collision, ext):
    folder = _mesh_folder(tmp_path, collision, ext)
    assert list(load_assets(folder).vehicles) == ["compact", "sedan", "van", "boxcar"]
    town = build_town(TownConfig(style="suburb", size_m=80, assets_dir=str(folder),
                                 vehicles=("boxcar",), parking_density=1.0, lane_density=1.0), 1)
    (model,) = town.car_models
    assert isinstance(model, MeshCarModel)
    assert np.allclose([model.length, model.width, model.cabin_top], [4.2, 1.8, 1.3])
    # turned into the vehicle frame: the cabin (higher part) sits behind the centre (x < 0)
    v = model.vertices
    assert np.isclose(v[v[:, 2] > 1.2, 0].mean(), -0.5) and np.isclose(v[:, 2].min(), 0.0)
    pool = town.vehicle_pool
    assert len(pool) >= 3 and all(s.car_model is model and s.settled for s in pool)
    for s in pool:
        T = s.T_world_obj
        assert T[2, 2] > 0.995                                  # upright
        ground = float(town.ground_height(T[0, 3], T[1, 3]))
        assert abs(T[2, 3] - ground) < 0.03, (T[2, 3], ground)  # resting on the ground
        assert np.hypot(T[0, 3] - s.x, T[1, 3] - s.y) < 0.1
    cars = [o for o in town.scene.objects if o.name.startswith("vehicle_")]
    assert cars and all(o.semantic_class == VEHICLE for o in cars)
    ids = [o.instance_id for o in town.scene.objects]
    assert len(ids) == len(set(ids))
    assert all(len(o.vertices) == len(v) and o.texture and o.texture.startswith("car_") for o in cars)
    assert town.layout["car_models"] == [{"name": "boxcar", "length": model.length,
                                          "width": model.width, "height": model.cabin_top}]
    moved = draw_transients(town, np.random.default_rng(0), 1.0)
    assert all(o.semantic_class == VEHICLE for o in moved)


def test_bad_mesh_vehicle_files(tmp_path):
    folder = _mesh_folder(tmp_path, "box")
    yaml_file = folder / "vehicles" / "boxcar.yaml"
    yaml_file.write_text(yaml_file.read_text().replace("boxcar.obj", "missing.obj"))
    with pytest.raises(ConfigError, match=r"boxcar.yaml: 'mesh.file' is 'missing.obj': no such file"):
        load_assets(folder)
    yaml_file.write_text("class: vehicle\nweight: 1.0\nmesh: {file: boxcar.obj, up: +z, forward: -z}\n")
    with pytest.raises(ConfigError, match="boxcar.yaml: 'mesh': 'up' \\+z and 'forward' -z"):
        load_assets(folder)
    yaml_file.write_text("class: truck\nweight: 1.0\nmesh: {file: boxcar.obj}\n")
    with pytest.raises(ConfigError, match="boxcar.yaml: 'class' is 'truck'"):
        load_assets(folder)
    yaml_file.write_text("class: vehicle\nweight: 1.0\nmesh: {file: boxcar.obj, scale: 100.0, up: +y}\n")
    with pytest.raises(ConfigError, match="measures 180 x"):
        build_town(TownConfig(size_m=80, assets_dir=str(folder), vehicles=("boxcar",)), 1)


def test_experiment_datasets_resolve_assets_dir_from_their_scenario(tmp_path, monkeypatch):
    """An experiment's dataset entry (with or without scenario overrides) reads a town's
    relative assets_dir from the scenario's folder, wherever the experiment runs."""
    from cross.experiments.config import DatasetEntry
    from cross.experiments.plan import validate_scenario
    scenario = _scenario_with_own_assets(tmp_path)
    monkeypatch.chdir(ASSETS_DIR)
    entry = DatasetEntry(name="d", scenario=str(scenario))
    for overrides in ({}, {"seed": 3}):
        town = validate_scenario(entry, overrides, "e.yaml").towns.same_area[0]
        assert town.assets_dir == str(tmp_path / "mine") and town.style == "pastel"
