"""cross experiment: the tiny grid runs, writes results.json / results.md / plots, and a second
invocation skips the finished runs."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from simworld.config import load_config

from cross.experiments.config import ExperimentConfig
from cross.experiments.experiment import run_experiment
from cross.experiments.record import RunRecord
from cross.models.inference import SEARCH_VERSION

from conftest import ROOT


def test_shipped_experiments_validate():
    for name in ("tiny", "supervision"):
        exp = load_config(ExperimentConfig, ROOT / "scenarios" / "experiments" / f"{name}.yaml")
        assert exp.seeds
    sup = load_config(ExperimentConfig, ROOT / "scenarios" / "experiments" / "supervision.yaml")
    assert sup.grid["loss.supervision"] == ["full", "weak_2dof", "weak_3dof"]
    assert len(sup.seeds) == 3 and sup.splits == ["test_same", "test_cross"]


def test_tiny_experiment_resumes(tiny_dataset, tmp_path):
    import pytest

    from simworld.config import ConfigError
    doc = yaml.safe_load((ROOT / "scenarios" / "experiments" / "tiny.yaml").read_text())
    doc["datasets"] = [{"name": "tiny", "path": str(tiny_dataset)}]  # reuse the session dataset
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    run_experiment(exp, out, progress=False)
    res = json.loads((out / "results.json").read_text())
    assert len(res["rows"]) == 4
    fp = json.loads((tiny_dataset / "dataset.json").read_text())["fingerprint"]
    for row in res["rows"]:
        assert row["dataset_fingerprint"] == fp
        assert row["settings"]["loss.supervision"] in ("full", "weak_2dof")
        assert row["metrics"]["test_same"]["n"] == 2
    md = (out / "results.md").read_text()
    assert "supervision=full" in md and "±" in md and "spread" in md
    assert list((out / "plots").glob("cdf-*.png"))
    assert not list((out / "plots").glob("learning-*.png"))   # val_every 0: one point, no curve
    logs = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/train_log.jsonl")}
    assert len(logs) == 4
    # a finished run is skipped; a run that lost its done marker is re-evaluated, not retrained
    (next(iter(sorted(out.glob("runs/*/*/done.json"))))).unlink()
    run_experiment(exp, out, progress=False)
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    assert len(json.loads((out / "results.json").read_text())["rows"]) == 4
    # a split added later is evaluated on the finished runs (not retrained); the old one kept
    metrics = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics-test_same.json")}
    doc["splits"] = ["test_same", "val"]
    exp.write_text(yaml.safe_dump(doc))
    run_experiment(exp, out, progress=False)
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert all(set(r["metrics"]) == {"test_same", "val"} for r in rows)
    assert {p: p.stat().st_mtime_ns for p in metrics} == metrics
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    # a finished run trained with another config is refused, not silently reused
    doc["overrides"]["optim.weight_decay"] = 0.5
    exp.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="another training config"):
        run_experiment(exp, out, progress=False)
    assert json.loads((out / "results.json").read_text())["complete"] is False


# ---------------------------------------------------------------------------------------------
# every shipped experiment validates (no training), and what the paper tables need is in them

import math
import subprocess
import sys

import pytest

from simworld.config import ConfigError

from cross.experiments.config import settings_of, value_token
from cross.experiments.plan import dataset_key, describe_plan, plan_experiment

EXPERIMENTS = ROOT / "scenarios" / "experiments"
SHIPPED = sorted(p.stem for p in EXPERIMENTS.glob("*.yaml"))
PAPER = ("semantics", "structure", "geometry", "ablation", "robustness", "efficiency", "oracle",
         "sweep-appearance", "sweep-transients", "sweep-mono-prior", "sweep-label-noise")


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_experiment_plans(name, tmp_path):
    plan = plan_experiment(EXPERIMENTS / f"{name}.yaml", tmp_path / "out")
    exp = plan.exp
    assert len(plan.runs) == len(plan.settings) * len(exp.seeds) * len(exp.datasets)
    assert len({r.run_dir for r in plan.runs}) == len(plan.runs)
    for r in plan.runs:   # the run's own overrides reached its TrainConfig
        assert r.config.seed == r.seed
        assert r.config.data.cache_dir == str(tmp_path / "out" / "cache")
    text = (EXPERIMENTS / f"{name}.yaml").read_text()
    assert text.startswith("#") and ("Estimated CPU time" in text or name in ("tiny",
                                     "supervision", "supervision-short"))
    assert describe_plan(plan).splitlines()[0].startswith(f"experiment {exp.name} ")
    assert not (tmp_path / "out").exists()       # planning writes nothing


def test_paper_experiments_have_their_rows(tmp_path):
    assert set(PAPER) <= set(SHIPPED)
    plans = {n: plan_experiment(EXPERIMENTS / f"{n}.yaml", tmp_path / n) for n in PAPER}
    for n in ("semantics", "structure", "geometry", "ablation", "robustness", "efficiency"):
        assert len(plans[n].exp.seeds) == 3, n     # headline comparisons: 3 seeds
    for n in PAPER:
        if n.startswith("sweep-"):
            assert plans[n].exp.x_key and all(s.x is not None for s in plans[n].settings)
    cfgs = lambda n: {r.setting.name: r.config for r in plans[n].runs if r.seed == 0}
    ab = cfgs("ablation")
    rows = lambda c: (getattr(c.model.objective, "alignment", "3d"), c.model.matching.kind,
                      c.model.objective.kind == "regression")
    assert [rows(c) for c in ab.values()] == [
        ("2d", "pointwise", True), ("3d", "pointwise", True), ("3d", "structure", True),
        ("3d", "structure", False)]
    st = cfgs("structure")
    assert st["full"].loss.supervision == "full" and st["weak_2dof"].loss.supervision == "weak_2dof"
    assert st["wo-mono"].loss.mono_weight == 0 and st["full"].loss.mono_weight > 0
    assert st["wo-3dga"].model.objective.alignment == "2d"
    assert plans["structure"].exp.analyses == ["depth"]
    sem = cfgs("semantics")
    assert sem["wo-sam"].model.matching.kind == "pointwise"
    assert sem["wo-sam"].model.objective.kind == "ranking"
    assert sem["full"].model.matching.kind == "structure" and plans["semantics"].exp.analyses == [
        "semantics"]
    # the analyses on the recipe train exactly as the ablation's CROSS row, on its dataset, so
    # `--reuse-runs` an ablation folder leaves them only their evaluation and analyses
    from cross.train.config import same_training
    eff128 = next(k for k, c in cfgs("efficiency").items() if tuple(c.data.ground_size) == (128, 64))
    for n, row in (("oracle", "default"), ("robustness", "default"), ("semantics", "full"),
                   ("efficiency", eff128)):
        c = cfgs(n)[row]
        assert same_training(c, ab["cross"]) and c.optim.max_steps == ab["cross"].optim.max_steps, n
        assert plans[n].datasets[0].root.name == plans["ablation"].datasets[0].root.name, n
    # and the kitti-like analyses' CROSS rows as recipe-kitti's runs
    rk = plan_experiment(EXPERIMENTS / "recipe-kitti.yaml", tmp_path / "rk")
    for n, row in (("geometry", "cross"), ("structure", "full")):
        c, ref = cfgs(n)[row], rk.runs[0].config
        assert same_training(c, ref) and c.optim.max_steps == ref.optim.max_steps, n
        assert plans[n].datasets[0].root.name == rk.datasets[0].root.name, n
    geo = cfgs("geometry")
    assert geo["cross"].model.objective.kind == "ranking"
    assert geo["wo-hr"].model.objective.kind == "regression"
    rob = next(iter(cfgs("robustness").values()))
    assert sorted({s.translation_noise_m for s in rob.eval.settings}) == [10, 20, 30, 40]
    # exhaustive robustness settings: 33 steps per axis at every noise level (the authors'
    # evaluation grid), so both searches cover every noise level
    ex = [s for s in rob.eval.settings if s.search == "exhaustive"]
    assert sorted(s.translation_noise_m for s in ex) == [10, 20, 30, 40]
    assert {s.n_xy for s in ex} == {33}
    eff = cfgs("efficiency")
    assert sorted(tuple(c.data.ground_size) for c in eff.values()) == [(64, 32), (96, 48),
                                                                        (128, 64)]
    noise = cfgs("sweep-label-noise")
    assert sorted(c.data.yaw_label_noise_deg for c in noise.values()) == [0, 5, 10, 20]
    assert {c.loss.supervision for c in noise.values()} == {"weak_2dof"}
    mono = {s.x: r.config.data.mono_prior for s, r in
            ((r.setting, r) for r in plans["sweep-mono-prior"].runs if r.seed == 0)}
    from cross.data.derive import MonoPriorConfig
    assert mono[1.0] == MonoPriorConfig()        # corruption 1 is the default prior
    assert mono[0.0].noise_std == 0 and mono[4.0].noise_std == pytest.approx(0.12)


def test_transient_and_appearance_sweeps_change_only_their_scenario_key(tmp_path):
    from simworld.config import apply_overrides, load_yaml, validate
    from simworld.scenario import Scenario, load_scenario
    base = load_scenario(ROOT / "scenarios" / "vigor-like.yaml").resolved()
    tr = plan_experiment(EXPERIMENTS / "sweep-transients.yaml", tmp_path / "t")
    assert [d.scenario_overrides for d in tr.datasets] == [
        {"transients.probability": p} for p in (0.0, 0.5, 1.0)]
    assert len({d.root for d in tr.datasets}) == 3
    ap = plan_experiment(EXPERIMENTS / "sweep-appearance.yaml", tmp_path / "a")
    assert [s.x for s in ap.settings] == [0.0, 1.0, 2.0, 3.0]
    raw = load_yaml(ROOT / "scenarios" / "vigor-like.yaml")
    for d, s in zip(ap.datasets, ap.settings):
        scen = validate(Scenario, apply_overrides(raw, d.scenario_overrides, "x"), "x").resolved()
        sat, ref = scen["appearance"]["satellite"], base["appearance"]["satellite"]
        assert {k: v for k, v in scen.items() if k != "appearance"} == \
            {k: v for k, v in base.items() if k != "appearance"}
        assert {k: v for k, v in sat.items() if k not in ("rgb_gain", "rgb_offset")} == \
            {k: v for k, v in ref.items() if k not in ("rgb_gain", "rgb_offset")}
        g = s.x   # gain = 1 + g (default - 1), offset = g x default, per bound
        for got, want in zip(sat["rgb_gain"], ref["rgb_gain"]):
            assert got == pytest.approx([1 + g * (w - 1) for w in want])
        for got, want in zip(sat["rgb_offset"], ref["rgb_offset"]):
            assert got == pytest.approx([g * w for w in want])


def test_settings_names_labels_and_knob():
    from cross.experiments.config import ExperimentConfig
    exp = ExperimentConfig.model_validate({
        "name": "t", "datasets": [{"name": "d", "scenario": "scenarios/tiny.yaml"}],
        "train_config": "scenarios/train/tiny.yaml",
        "variants": [{"name": "a", "overrides": {"loss.mono_weight": 0.0}},
                     {"name": "b", "overrides": {"loss.mono_weight": 0.2}}],
        "grid": {"data.ground_size": [[64, 32], [32, 16]], "optim.lr": [0.001]},
        "x_key": "optim.lr"})
    ss = settings_of(exp)
    assert [s.name for s in ss] == ["a_ground_size=64x32_lr=0.001", "a_ground_size=32x16_lr=0.001",
                                    "b_ground_size=64x32_lr=0.001", "b_ground_size=32x16_lr=0.001"]
    assert ss[1].label == "a, ground_size=32x16, lr=0.001" and ss[1].group == "a, ground_size=32x16"
    assert ss[1].x == 0.001
    assert ss[2].overrides == {"loss.mono_weight": 0.2, "data.ground_size": [64, 32],
                               "optim.lr": 0.001}
    assert value_token({"a": 1}).startswith("h") and value_token("x/y z") == "x-y-z"


def _write(tmp_path, doc, name="exp.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


TINY_DOC = {"name": "bad", "datasets": [{"name": "tiny", "scenario": "scenarios/tiny.yaml"}],
            "train_config": "scenarios/train/tiny.yaml", "seeds": [0]}


@pytest.mark.parametrize("change, words", [
    ({"varients": []}, ["unknown key 'varients'"]),
    ({"variants": [{"name": "v", "overrides": {"loss.bogus": 1}}]}, ["setting 'v'", "loss.bogus"]),
    ({"grid": {"scenario.transients.probability": [1.5]}}, ["transients.probability", "1.5"]),
    ({"grid": {"scenario.transients.bogus": [1]}}, ["transients.bogus"]),
    ({"analyses": ["bogus"]}, ["bogus", "semantics", "depth", "geometry", "oracle"]),
    ({"grid": {"loss.supervision": ["full"]}, "x_key": "loss.supervision"}, ["x_key"]),
    ({"x_key": "knob", "variants": [{"name": "v"}]}, ["x_key 'knob'", "'x'"]),
    ({"variants": [{"name": "a/b"}]}, ["variants.0.name"]),
    ({"variants": [{"name": "v", "overrides": {"seed": 3}}]}, ["'seed'"]),
    ({"variants": [{"name": "v", "overrides": {"loss.supervision": "full"}}],
      "grid": {"loss.supervision": ["full"]}}, ["loss.supervision", "variant 'v'"]),
    ({"train_config": "scenarios/train/tiny-{supervision}.yaml"}, ["{supervision}"]),
    ({"search": "exhaustive", "overrides": {"eval.settings": [{"search": "c2f"}]}},
     ["search 'exhaustive'"]),
    ({"splits": ["test_sideways"]}, ["test_sideways"]),
    ({"splits": ["test_cross"], "grid": {"scenario.splits.test_cross": [0]}},
     ["'test_cross' has no samples"]),
])
def test_bad_experiment_keys_one_sentence(change, words, tmp_path):
    p = _write(tmp_path, dict(TINY_DOC, **change))
    with pytest.raises(ConfigError) as e:
        plan_experiment(p, tmp_path / "out")
    msg = str(e.value)
    assert msg.startswith(str(p)) and msg.endswith(".") and "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    assert not (tmp_path / "out").exists()


def test_scenario_override_of_existing_dataset_is_refused(tiny_dataset, tmp_path):
    doc = dict(TINY_DOC, datasets=[{"name": "tiny", "path": str(tiny_dataset)}],
               grid={"scenario.transients.probability": [0.0]})
    with pytest.raises(ConfigError, match="existing folder"):
        plan_experiment(_write(tmp_path, doc), tmp_path / "out")


def test_dataset_key_unchanged_without_overrides():
    import hashlib

    from cross.experiments.config import DatasetEntry
    e = DatasetEntry(name="t", scenario="scenarios/tiny.yaml", limit=8)
    text = (ROOT / "scenarios" / "tiny.yaml").read_text()
    old = hashlib.sha256(json.dumps({"scenario": text, "limit": 8, "seed": None})
                         .encode()).hexdigest()[:12]
    assert dataset_key(e) == dataset_key(e, {}) == old    # older experiment folders still match
    assert dataset_key(e, {"transients.probability": 0.0}) not in (old, dataset_key(
        e, {"transients.probability": 1.0}))


def test_dry_run_cli_lists_runs_and_writes_nothing(tmp_path, capsys):
    from cross.cli import main
    out = tmp_path / "out"
    assert main(["experiment", str(EXPERIMENTS / "structure.yaml"), "--out", str(out),
                 "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert ("12 runs = 4 settings x 3 seeds x 1 datasets; 0 done, 0 to reuse, 12 to train"
            in text)
    assert text.count("  todo  kitti-like/") == 12 and "wo-3dga-seed2" in text
    assert not out.exists()


def test_seeds_and_settings_plan_a_part_of_the_experiment(tmp_path, capsys):
    """--seeds / --settings: the part's runs are exactly the file's runs of those seeds and
    settings (same configs, so the whole experiment adopts them); anything else is refused."""
    from cross.cli import main
    path = EXPERIMENTS / "recipe-weak.yaml"
    whole = plan_experiment(path, tmp_path / "all")
    part = plan_experiment(path, tmp_path / "part", seeds=[2, 1], settings=["supervision=weak_3dof"])
    assert [(r.setting.name, r.seed) for r in part.runs] == [
        ("supervision=weak_3dof", 1), ("supervision=weak_3dof", 2)]
    same = {(r.setting.name, r.seed): r.config for r in whole.runs}
    for r in part.runs:
        assert r.config.model_dump(exclude={"data": {"cache_dir"}}) == \
            same[(r.setting.name, r.seed)].model_dump(exclude={"data": {"cache_dir"}})
    assert part.exp.seeds == [1, 2] and [s.name for s in part.settings] == ["supervision=weak_3dof"]
    with pytest.raises(ConfigError, match=r"--seeds 3 must be distinct seeds of the file's "
                                          r"seeds \[0, 1, 2\]"):
        plan_experiment(path, tmp_path / "x", seeds=[3])
    with pytest.raises(ConfigError, match="unknown setting 'weak_3dof'; the file's settings are "
                                          "supervision=weak_2dof, supervision=weak_3dof"):
        plan_experiment(path, tmp_path / "x", settings=["weak_3dof"])
    assert main(["experiment", str(path), "--out", str(tmp_path / "part"), "--dry-run",
                 "--seeds", "0"]) == 0
    text = capsys.readouterr().out
    assert "2 runs = 2 settings x 1 seeds x 1 datasets" in text and "-seed0" in text
    assert "-seed1" not in text and not (tmp_path / "part").exists()


def test_dataset_names_plan_the_part_of_one_dataset(tmp_path, capsys):
    """--dataset-names: the part holds exactly the whole plan's runs of that dataset (same
    configs and run folders' names), in the file's order; an unknown name is refused."""
    from cross.cli import main
    path = EXPERIMENTS / "supervision.yaml"
    whole = plan_experiment(path, tmp_path / "all")
    part = plan_experiment(path, tmp_path / "part", seeds=[0],
                           settings=["supervision=weak_3dof"], dataset_names=["kitti-like"])
    assert [r.name for r in part.runs] == ["kitti-like/supervision=weak_3dof-seed0"]
    assert [d.entry.name for d in part.datasets] == ["kitti-like"]
    same = {r.name: r.config for r in whole.runs}
    assert part.runs[0].config.model_dump(exclude={"data": {"cache_dir"}}) == \
        same[part.runs[0].name].model_dump(exclude={"data": {"cache_dir"}})
    assert {r.dataset.key for r in part.runs} == {r.dataset.key for r in whole.runs
                                                  if r.dataset.entry.name == "kitti-like"}
    with pytest.raises(ConfigError, match=r"--dataset-names kitti must be distinct dataset "
                                          r"names of the file's datasets \(vigor-like, "
                                          r"kitti-like\)"):
        plan_experiment(path, tmp_path / "x", dataset_names=["kitti"])
    assert main(["experiment", str(path), "--out", str(tmp_path / "part"), "--dry-run",
                 "--dataset-names", "vigor-like"]) == 0
    text = capsys.readouterr().out
    assert "9 runs = 3 settings x 3 seeds x 1 datasets" in text
    assert "todo  vigor-like/" in text and "kitti-like/" not in text


def test_registry_imports_analyses_lazily():
    code = ("import sys; from cross.experiments.plan import plan_experiment; "
            f"plan_experiment({str(EXPERIMENTS / 'structure.yaml')!r}, '/nonexistent/out'); "
            "from cross.analysis import registry; registry.check_names(['depth'], 'x'); "
            "print(sorted(m for m in sys.modules if m.startswith('cross.analysis.')))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "['cross.analysis.registry']"


# ---------------------------------------------------------------------------------------------
# variants + a scenario override + an analysis + the knob, on the tiny scenario (one short run each)


def _depth_available() -> bool:
    from cross.analysis.registry import available
    return available("depth")


RICH = {
    "name": "tiny-rich",
    "datasets": [{"name": "tiny", "scenario": "scenarios/tiny.yaml", "limit": 8}],
    "train_config": "scenarios/train/tiny.yaml",
    "overrides": {"optim.max_steps": 3, "eval.val_every": 0, "eval.val_max_samples": 2,
                  "eval.settings": [{"orientation_noise_deg": 180, "translation_noise_m": 10,
                                     "search": "c2f"}]},
    "variants": [{"name": "mono", "x": 0.1, "overrides": {"loss.mono_weight": 0.1}},
                 {"name": "nomono", "x": 0.0, "overrides": {"loss.mono_weight": 0.0}}],
    "grid": {"scenario.transients.probability": [0.0]},
    "x_key": "mono_weight",
    "seeds": [0],
    "splits": ["test_same"],
    "max_analysis_samples": 1,
}


@pytest.fixture(scope="module")
def rich(tmp_path_factory):
    from cross.experiments.experiment import run_experiment
    base = tmp_path_factory.mktemp("rich")
    doc = dict(RICH, analyses=["depth"] if _depth_available() else [])
    path = _write(base, doc)
    out = base / "out"
    run_experiment(path, out, progress=False)
    return path, out, doc


def test_rich_experiment_datasets_runs_and_rows(rich):
    path, out, doc = rich
    folders = [p for p in (out / "datasets").iterdir() if p.is_dir()]
    assert len(folders) == 1                                # one override -> one dataset
    ds = json.loads((folders[0] / "dataset.json").read_text())
    assert ds["scenario"]["transients"]["probability"] == 0.0   # the override took effect
    from cross.experiments.config import DatasetEntry
    entry = DatasetEntry(**RICH["datasets"][0])
    assert folders[0].name == f"tiny-{dataset_key(entry, {'transients.probability': 0.0})}"
    res = json.loads((out / "results.json").read_text())
    assert res["complete"] and res["n_planned"] == 2
    assert [r["setting"] for r in res["rows"]] == ["mono_probability=0.0", "nomono_probability=0.0"]
    for r, mono_w, x in zip(res["rows"], (0.1, 0.0), (0.1, 0.0)):
        cfg = json.loads((out / r["run_rel"] / "config.json").read_text())
        assert cfg["loss"]["mono_weight"] == mono_w and r["x"] == x
        assert r["group"] == "probability=0.0" and r["variant"] in ("mono", "nomono")
        assert r["dataset_fingerprint"] == ds["fingerprint"]
        # the experiment's eval.settings override is what the run evaluated
        assert [s["setting"] for s in r["metrics"]["test_same"]["by_setting"]] == [
            "ori180_t10_c2f"]
        done = json.loads((out / r["run_rel"] / "done.json").read_text())
        assert done["time"]["train_s"] > 0 and done["time"]["eval_s"] > 0
        assert r["time"] == {k: done["time"][k] for k in ("train_s", "eval_s", "analysis_s")}
    assert res["time"]["runs_s"] == pytest.approx(sum(sum(r["time"].values())
                                                      for r in res["rows"]))
    assert {d["fingerprint"] for d in res["datasets"]} == {ds["fingerprint"]}
    md = (out / "results.md").read_text()
    assert "Reproduce: `cross experiment" in md and ds["fingerprint"] in md
    assert "| mono, probability=0.0 |" in md and "`loss.mono_weight: 0.0`" in md
    for metric in ("loc_median_m", "ori_median_deg"):
        assert (out / "plots" / f"{metric}-vs-mono_weight.png").is_file()


def test_rich_experiment_analyses_saved_and_resumed(rich):
    path, out, doc = rich
    if not doc["analyses"]:
        pytest.skip("cross/analysis/depth.py is not there yet")
    from cross.experiments.experiment import run_experiment
    res = json.loads((out / "results.json").read_text())
    saved = {}
    for r in res["rows"]:
        p = out / r["run_rel"] / "analysis" / "depth-test_same.json"
        a = json.loads(p.read_text())
        assert a["max_samples"] == 1 and a["analysis"] == "depth"
        assert r["analyses"]["depth"]["test_same"]["rows"] == a["rows"]
        assert set(a["rows"]) >= {"model", "mono_prior"}
        assert r["time"]["analysis_s"] == pytest.approx(a["time_s"])
        for f in a["figures"]:
            assert (p.parent / "depth-test_same" / f).is_file()
        saved[p] = p.stat().st_mtime_ns
    md = (out / "results.md").read_text()
    assert "analysis depth · tiny · test_same" in md and "abs_rel" in md
    assert "| nomono, probability=0.0 − mono, probability=0.0 | model |" in md
    logs = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/train_log.jsonl")}
    run_experiment(path, out, progress=False)        # everything done: nothing recomputed
    assert {p: p.stat().st_mtime_ns for p in saved} == saved
    assert {p: p.stat().st_mtime_ns for p in logs} == logs


def test_reuse_runs_adopts_identical_training_and_evaluates_it_anew(rich, tmp_path):
    """--reuse-runs: a run that would train exactly as a finished one elsewhere copies its
    weights and logs (no training) and is evaluated under this experiment's settings; a run
    with another training config trains."""
    import torch

    from cross.experiments.experiment import run_experiment
    from cross.experiments.reuse import index_finished_runs
    _, src_out, doc = rich
    src_mono = src_out / "runs" / "tiny" / "mono_probability=0.0-seed0"
    setting = {"orientation_noise_deg": 180, "translation_noise_m": 10, "search": "c2f"}
    doc2 = dict(doc, name="reuse", analyses=[], variants=[
        doc["variants"][0], {"name": "mono2", "x": 0.2, "overrides": {"loss.mono_weight": 0.2}}],
        overrides=dict(doc["overrides"], **{
            # new test settings; the validation setting (it picks best.pt) stays the same
            "eval.settings": [dict(setting, translation_noise_m=5)],
            "eval.val_setting": setting}))
    path, out = _write(tmp_path, doc2), tmp_path / "out"
    finished = index_finished_runs([src_out])
    plan = plan_experiment(path, out, src_out / "datasets")
    assert "2 runs = 2 settings x 1 seeds x 1 datasets; 0 done, 1 to reuse, 1 to train" in \
        describe_plan(plan, finished)
    # refused: another schedule length, another dataset
    cfg, fp = plan.runs[0].config, rows_fp(src_out)
    from cross.experiments.reuse import find_same_training
    assert find_same_training(cfg, fp, finished).run_dir == src_mono.resolve()
    longer = cfg.model_copy(update={"optim": cfg.optim.model_copy(update={"max_steps": 4})})
    assert find_same_training(longer, fp, finished) is None
    assert find_same_training(cfg, "another-fingerprint", finished) is None
    run_experiment(path, out, progress=False, datasets_dir=src_out / "datasets",
                   reuse_runs=[src_out])
    rows = {r["variant"]: r for r in json.loads((out / "results.json").read_text())["rows"]}
    reused, trained = out / rows["mono"]["run_rel"], out / rows["mono2"]["run_rel"]
    assert rows["mono"]["reused_from"] == str(src_mono.resolve())
    assert rows["mono2"]["reused_from"] is None
    assert rows["mono"]["time"]["train_s"] == 0 and rows["mono2"]["time"]["train_s"] > 0
    assert (reused / "train_log.jsonl").read_bytes() == (src_mono / "train_log.jsonl").read_bytes()
    a, b = torch.load(reused / "best.pt"), torch.load(src_mono / "best.pt")
    assert a["step"] == b["step"] and all(torch.equal(a["model"][k], b["model"][k])
                                          for k in b["model"])
    cfg = json.loads(a["config"])   # the checkpoint carries this experiment's config
    assert cfg["data"]["cache_dir"] == str(out / "cache")
    assert json.loads((reused / "run.json").read_text())["reused_from"] == str(src_mono.resolve())
    assert [s["setting"] for s in rows["mono"]["metrics"]["test_same"]["by_setting"]] == [
        "ori180_t5_c2f"]
    md = (out / "results.md").read_text()
    assert f"1 run adopted, not retrained, from identical runs of `{src_out}`" in md
    row = next(l for l in md.splitlines() if l.startswith("| mono, probability=0.0 |"))
    assert row.split(" | ")[3:5] == ["1", "adopted"]     # runs, mean train
    # changed test settings re-evaluate finished runs; nothing is retrained
    logs = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/train_log.jsonl")}
    doc2["overrides"]["eval.settings"] = [dict(setting, translation_noise_m=7)]
    run_experiment(_write(tmp_path, doc2), out, progress=False,
                   datasets_dir=src_out / "datasets")
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert all([s["setting"] for s in r["metrics"]["test_same"]["by_setting"]] == [
        "ori180_t7_c2f"] for r in rows)
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    # metrics of an older search code (a record without search_version) are re-evaluated too
    for done in out.glob("runs/*/*/done.json"):
        state = json.loads(done.read_text())
        state["eval"].pop("search_version")
        state["metrics"]["test_same"]["loc_median_m"] = -1.0   # what the old search gave
        done.write_text(json.dumps(state))
    run_experiment(_write(tmp_path, doc2), out, progress=False,
                   datasets_dir=src_out / "datasets")
    for done in out.glob("runs/*/*/done.json"):
        state = json.loads(done.read_text())
        assert state["eval"]["search_version"] == SEARCH_VERSION
        assert state["metrics"]["test_same"]["loc_median_m"] > 0
    assert {p: p.stat().st_mtime_ns for p in logs} == logs
    with pytest.raises(ConfigError, match="not an experiment folder"):
        index_finished_runs([tmp_path / "nope"])


def rows_fp(out):
    return json.loads((out / "results.json").read_text())["rows"][0]["dataset_fingerprint"]


def test_same_training_ignores_cache_and_test_settings_not_validation():
    from cross.evaluation.config import EvalSetting
    from cross.train.config import TrainConfig, same_training
    base = TrainConfig()
    a = base.model_copy(update={"data": base.data.model_copy(update={"cache_dir": "/x"})})
    assert same_training(base, a)
    assert same_training(base, a.model_copy(update={"name": "other", "tensorboard": False,
                                                     "checkpoint_every": 7}))
    first = base.eval.settings[0]
    more = base.eval.model_copy(update={"settings": [first, EvalSetting(
        orientation_noise_deg=0, search="exhaustive")]})
    assert same_training(base, base.model_copy(update={"eval": more}))
    other_first = base.eval.model_copy(update={"settings": [EvalSetting(
        orientation_noise_deg=0, search="c2f")]})
    assert not same_training(base, base.model_copy(update={"eval": other_first}))
    assert not same_training(base, base.model_copy(update={"seed": 1}))
    for section, key, value in (("eval", "val_every", 7), ("eval", "noise_seed", 3),
                                ("optim", "lr", 0.5)):
        changed = getattr(base, section).model_copy(update={key: value})
        assert not same_training(base, base.model_copy(update={section: changed})), key
    longer = base.optim.model_copy(update={"max_steps": 99})   # resume extends a run
    assert same_training(base, base.model_copy(update={"optim": longer}))


def test_reuse_runs_adopts_the_evaluation_where_it_is_the_same(rich, tmp_path):
    """A donor evaluated exactly as the adopting experiment evaluates (search, max samples,
    settings, dataset) hands over its test metrics and predictions: nothing is re-evaluated;
    a split the donor lacks is evaluated."""
    from cross.experiments.experiment import run_experiment
    _, src_out, doc = rich
    src = src_out / "runs" / "tiny" / "mono_probability=0.0-seed0"
    doc3 = dict(doc, name="reuse-eval", analyses=[], variants=[doc["variants"][0]],
                splits=["test_same", "test_cross"])
    out = tmp_path / "out"
    run_experiment(_write(tmp_path, doc3), out, progress=False,
                   datasets_dir=src_out / "datasets", reuse_runs=[src_out])
    row = json.loads((out / "results.json").read_text())["rows"][0]
    run = out / row["run_rel"]
    donor = json.loads((src / "done.json").read_text())
    assert row["reused_from"] == str(src.resolve()) and row["time"]["train_s"] == 0
    assert row["metrics"]["test_same"] == donor["metrics"]["test_same"]
    mine, theirs = run / "predictions-test_same.jsonl", src / "predictions-test_same.jsonl"
    assert mine.read_bytes() == theirs.read_bytes()
    assert mine.stat().st_mtime_ns == theirs.stat().st_mtime_ns   # copied, not evaluated again
    assert "test_cross" not in donor["metrics"] and row["metrics"]["test_cross"]["by_setting"]


def test_reuse_runs_adopts_the_analyses_whose_inputs_hold(rich, tmp_path):
    """An adopted run brings its donor's analysis documents: the same analysis on the same
    checkpoint, settings, dataset and max samples is not run again."""
    _, src_out, doc = rich
    if not doc["analyses"]:
        pytest.skip("no analyses in the rich experiment")
    from cross.experiments.experiment import run_experiment
    src = src_out / "runs" / "tiny" / "mono_probability=0.0-seed0"
    doc4 = dict(doc, name="reuse-analysis", variants=[doc["variants"][0]])
    out = tmp_path / "out"
    run_experiment(_write(tmp_path, doc4), out, progress=False,
                   datasets_dir=src_out / "datasets", reuse_runs=[src_out])
    row = json.loads((out / "results.json").read_text())["rows"][0]
    assert row["reused_from"] == str(src.resolve())
    name = "depth-test_same.json"
    mine, theirs = out / row["run_rel"] / "analysis" / name, src / "analysis" / name
    assert mine.read_bytes() == theirs.read_bytes()
    assert mine.stat().st_mtime_ns == theirs.stat().st_mtime_ns   # copied, not run again
    assert row["analyses"]["depth"]["test_same"]["rows"] == json.loads(theirs.read_text())["rows"]


def test_a_part_of_an_experiment_runs_alone_and_says_so(rich, tmp_path):
    """run_experiment(settings=...): only that setting's run (here adopted from the rich
    experiment), a complete part, and the command that made it."""
    from cross.experiments.experiment import run_experiment
    path, src_out, _ = rich
    out = tmp_path / "part"
    run_experiment(path, out, progress=False, datasets_dir=src_out / "datasets",
                   reuse_runs=[src_out], settings=["nomono_probability=0.0"], seeds=[0])
    doc = json.loads((out / "results.json").read_text())
    assert [r["variant"] for r in doc["rows"]] == ["nomono"] and doc["complete"]
    assert doc["n_planned"] == 1 and [s["name"] for s in doc["settings"]] == [
        "nomono_probability=0.0"]
    assert doc["command"].endswith("--seeds 0 --settings nomono_probability=0.0")
    assert sorted(p.name for p in (out / "runs" / "tiny").iterdir()) == [
        "nomono_probability=0.0-seed0"]


def test_no_train_leaves_out_the_runs_that_would_train(rich, tmp_path):
    """--no-train: the runs adoptable from --reuse-runs are adopted and evaluated, a setting
    with no finished run is left out untrained and named; the folder is a complete summary."""
    from cross.experiments.experiment import run_experiment
    from cross.experiments.summary import summarize
    _, src_out, doc = rich
    extra = {"name": "mono3", "x": 0.3, "overrides": {"loss.mono_weight": 0.3}}
    path = _write(tmp_path, dict(doc, variants=doc["variants"] + [extra]))
    out = tmp_path / "out"
    run_experiment(path, out, progress=False, datasets_dir=src_out / "datasets",
                   reuse_runs=[src_out], no_train=True)
    res = json.loads((out / "results.json").read_text())
    assert [r["variant"] for r in res["rows"]] == ["mono", "nomono"]
    assert all(r["reused_from"] for r in res["rows"])
    assert res["not_trained"] == ["tiny/mono3_probability=0.0-seed0"]
    assert res["complete"] and res["n_planned"] == 2 and res["command"].endswith(" --no-train")
    left = out / "runs" / "tiny" / "mono3_probability=0.0-seed0"
    assert not (left / "latest.pt").exists() and not (left / "done.json").exists()
    assert "left out (--no-train): `tiny/mono3_probability=0.0-seed0`" in (
        out / "results.md").read_text()
    assert "## Experiment tiny-rich" in summarize([out], tmp_path / "doc.md").read_text()


def test_summarize_builds_one_document(rich, tmp_path):
    from cross.experiments.summary import summarize
    _, out, doc = rich
    target = tmp_path / "docs" / "results.md"
    summarize([out], target, notes=["tiles moved since"])
    text = target.read_text()
    assert text.startswith("# Results of the experiments")
    assert "> Note: tiles moved since" in text and '--note "tiles moved since"' in text
    assert "cross summarize" in text and "## Experiment tiny-rich" in text
    assert "### Settings" in text and "### Datasets" in text and "±" in text
    links = [l[l.index("](") + 2:-1] for l in text.splitlines() if l.startswith("![")]
    assert any(l.endswith("loc_median_m-vs-mono_weight.png") for l in links)
    if doc["analyses"]:
        assert any("-depth-test_same-" in l for l in links)
    for l in links:   # relative, next to the document, copied
        assert l.startswith("results/tiny-rich/") and (target.parent / l).is_file()


def test_summary_names_the_folders_as_given(tmp_path, monkeypatch):
    """`cross summarize exp/NAME` where exp links elsewhere: the reproducing command and the
    adopted runs' donors read `exp/...`, and `--out` is the folder as given (renamed since)."""
    from cross.experiments.summary import as_given
    store = (tmp_path / "store").resolve()
    (store / "e").mkdir(parents=True)
    (tmp_path / "repo").mkdir()
    (tmp_path / "repo" / "exp").symlink_to(store)
    monkeypatch.chdir(tmp_path / "repo")
    doc = {"command": f"cross experiment a.yaml --out {store}/e-old --datasets {store}/datasets",
           "rows": [{"name": "r0", "reused_from": f"{store}/donor/runs/d/r0"}, {"name": "r1"}]}
    got = as_given(doc, Path("exp/e"))
    assert got["command"] == "cross experiment a.yaml --out exp/e --datasets exp/datasets"
    assert got["rows"] == [{"name": "r0", "reused_from": "exp/donor/runs/d/r0"}, {"name": "r1"}]
    assert as_given(doc, store / "e") == doc and doc["rows"][0]["reused_from"].startswith("/")


def test_summarize_stores_a_figure_shared_by_experiments_once(rich, tmp_path):
    import shutil

    from cross.experiments.summary import summarize
    _, out, _ = rich
    twin = tmp_path / "twin"
    shutil.copytree(out, twin, ignore=shutil.ignore_patterns("datasets", "cache", "*.pt"))
    doc = json.loads((twin / "results.json").read_text())
    (twin / "results.json").write_text(json.dumps(dict(doc, experiment="tiny-twin")))
    target = tmp_path / "docs" / "results.md"
    summarize([out, twin], target)
    text = target.read_text()
    twin_part = text[text.index("## Experiment tiny-twin"):]
    links = [l[l.index("](") + 2:-1] for l in twin_part.splitlines() if l.startswith("![")]
    assert links and all(l.startswith("results/tiny-rich/") for l in links)
    assert not list((target.parent / "results" / "tiny-twin").glob("*.png"))   # its snapshot only
    kept = json.loads((target.parent / "results" / "tiny-twin" / "results.json").read_text())
    assert all(f.startswith("../tiny-rich/") for _, f in kept["summary_snapshot"]["figures"])


def test_summarize_regenerates_from_its_snapshots_without_the_experiment_folders(rich, tmp_path):
    """Each section's results and figures are kept beside the document (results/<name>/
    results.json): summarizing those snapshot folders, the experiment folder gone, gives the
    same document but its header; a snapshot with a figure missing is refused by name."""
    import shutil

    from cross.experiments.summary import summarize
    _, out, _ = rich
    exp = tmp_path / "exp"
    shutil.copytree(out, exp, ignore=shutil.ignore_patterns("datasets", "cache", "*.pt"))
    target = tmp_path / "docs" / "results.md"
    summarize([exp], target)
    first = target.read_text()
    snap = target.parent / "results" / "tiny-rich"
    figures = sorted(p.name for p in snap.glob("*.png"))
    assert figures and (snap / "results.json").is_file()
    shutil.rmtree(exp)
    summarize([snap], target)                  # in place: its own folder is rewritten
    again = target.read_text()
    body = lambda t: t[t.index("## Experiment"):]
    assert body(again) == body(first) and "do not edit by hand" in again
    assert sorted(p.name for p in snap.glob("*.png")) == figures
    other = tmp_path / "elsewhere" / "r.md"    # and into another document
    summarize([snap], other)
    assert body(other.read_text()) == body(first).replace("](results/", "](r/")
    (snap / figures[0]).unlink()
    with pytest.raises(ConfigError, match=f"snapshot figure {figures[0]}"):
        summarize([snap], tmp_path / "r2.md")
    assert not (tmp_path / "r2.md").exists()


def test_summarize_merges_the_parts_of_one_experiment(rich, tmp_path):
    """Two folders each holding a part of one experiment (one setting each, trained in
    different sessions) summarize as one section: both rows, both parts named, every plan's run
    counted; the merged snapshot alone regenerates it. Parts that hold a run twice, or differ
    in a dataset's fingerprint or a setting's definition, are refused by name."""
    import shutil

    from cross.experiments.experiment import run_experiment
    from cross.experiments.summary import summarize
    path, src_out, _ = rich
    parts = []
    for setting in ("mono_probability=0.0", "nomono_probability=0.0"):
        out = tmp_path / f"part-{setting[:4]}"
        run_experiment(path, out, progress=False, datasets_dir=src_out / "datasets",
                       reuse_runs=[src_out], settings=[setting])
        parts.append(out)
    a = json.loads((parts[0] / "results.json").read_text())
    assert a["rows"][0]["search_version"] == 2      # rows record the search code that scored them
    target = tmp_path / "docs" / "results.md"
    summarize(parts, target)
    text = target.read_text()
    assert text.count("## Experiment tiny-rich") == 1 and "Merged from parts: " in text
    assert "2 of 2 planned runs" in text and "| mono, probability=0.0 |" in text
    assert "| nomono, probability=0.0 |" in text and "different search code" not in text
    snap = target.parent / "results" / "tiny-rich"
    merged = json.loads((snap / "results.json").read_text())
    assert [r["variant"] for r in merged["rows"]] == ["mono", "nomono"] and merged["complete"]
    assert [len(p["runs"]) for p in merged["parts"]] == [1, 1]
    names = sorted(p.name for p in snap.glob("*.png"))
    assert any(n.startswith("part1-") for n in names)     # each part's own CDFs kept
    body = lambda t: t[t.index("## Experiment"):]
    summarize([snap], tmp_path / "again.md")
    assert body((tmp_path / "again.md").read_text()) == body(text).replace(
        "](results/", "](again/")
    with pytest.raises(ConfigError, match="also in an earlier part"):
        summarize([parts[0], parts[0]], tmp_path / "r.md")
    # a merged snapshot merged again: the new part's figures take names of their own, so the
    # snapshot's part figures keep their bytes (a snapshot of mono holding part figures)
    half = tmp_path / "half-snap"
    shutil.copytree(snap, half)
    doc = json.loads((half / "results.json").read_text())
    doc["rows"] = [r for r in doc["rows"] if r["variant"] == "mono"]
    (half / "results.json").write_text(json.dumps(doc))
    kept = {}
    for n in names:   # the snapshot's own part figures, as an earlier third part drew them
        if n.startswith("part1-"):
            kept[n] = (snap / n).read_bytes() + b"earlier part"
            (half / n).write_bytes(kept[n])
    summarize([half, parts[1]], tmp_path / "twice" / "results.md")
    snap2 = tmp_path / "twice" / "results" / "tiny-rich"
    for n, data in kept.items():
        assert (snap2 / n).read_bytes() == data
    figs = json.loads((snap2 / "results.json").read_text())["summary_snapshot"]["figures"]
    assert any(f.startswith("part2-") for _, f in figs)      # the new part's CDFs, named anew
    odd = tmp_path / "odd"
    shutil.copytree(parts[1], odd, ignore=shutil.ignore_patterns("datasets", "cache", "*.pt"))
    doc = json.loads((odd / "results.json").read_text())   # a part scored before rows held it
    for r in doc["rows"]:
        r["search_version"] = None
    (odd / "results.json").write_text(json.dumps(doc))
    mixed = summarize([parts[0], odd], tmp_path / "mixed.md").read_text()
    assert "different search code (SEARCH_VERSION 2, unrecorded" in mixed
    assert ": searched with different code, not comparable" in mixed
    doc = json.loads((odd / "results.json").read_text())
    doc["datasets"][0]["fingerprint"] = "0" * 64
    (odd / "results.json").write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="not of one dataset"):
        summarize([parts[0], odd], tmp_path / "r.md")
    doc = json.loads((parts[1] / "results.json").read_text())
    doc["settings"][0]["name"] = "mono_probability=0.0"
    (odd / "results.json").write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="defined otherwise"):
        summarize([parts[0], odd], tmp_path / "r.md")
    assert not (tmp_path / "r.md").exists()


def test_summarize_refuses_missing_and_unfinished(rich, tmp_path):
    from cross.experiments.summary import summarize
    _, out, _ = rich
    with pytest.raises(ConfigError, match="no such experiment folder"):
        summarize([tmp_path / "nope"], tmp_path / "r.md")
    (tmp_path / "half").mkdir()
    with pytest.raises(ConfigError, match="no results.json"):
        summarize([out, tmp_path / "half"], tmp_path / "r.md")
    doc = json.loads((out / "results.json").read_text())
    (tmp_path / "partial").mkdir()
    (tmp_path / "partial" / "results.json").write_text(json.dumps(dict(doc, complete=False)))
    with pytest.raises(ConfigError, match="unfinished experiment"):
        summarize([tmp_path / "partial"], tmp_path / "r.md")
    assert not (tmp_path / "r.md").exists()


def test_knob_series_mean_std_over_seeds():
    from cross.experiments.results import knob_series
    def row(x, seed, med, group="g"):
        m = {"by_setting": [{"setting": "s", "loc_median_m": med}]}
        return RunRecord(name=f"r{x}{seed}{group}", dataset="d", settings={}, x=x, seed=seed,
                         group=group, metrics={"te": m})
    rows = [row(1.0, 0, 2.0), row(1.0, 1, 4.0), row(0.0, 0, 1.0), row(0.0, 1, 1.0),
            row(0.0, 0, 7.0, "h")]
    s = knob_series(rows, "loc_median_m")
    assert s[("d", "te", "s", "g")] == [(0.0, 1.0, 0.0, 2), (1.0, 3.0, math.sqrt(2.0), 2)]
    assert s[("d", "te", "s", "h")] == [(0.0, 7.0, 0.0, 1)]


def test_learning_curves_read_the_validation_log_last_entry_wins(tmp_path):
    from cross.experiments.results import validation_curve, write_learning_curves
    run = tmp_path / "run"
    run.mkdir()
    lines = [{"step": 250, "val_loc_median_m": 6.0, "setting": "ori180_t20_c2f"},
             {"step": 500, "val_loc_median_m": 3.0, "setting": "ori180_t20_c2f"},
             {"step": 500, "val_loc_median_m": 2.5, "setting": "ori180_t20_c2f"},  # resumed
             {"step": 750, "val_loc_median_m": 1.5, "setting": "ori180_t20_c2f"}]
    (run / "val_log.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    assert validation_curve(run) == ([250, 500, 750], [6.0, 2.5, 1.5], "ori180_t20_c2f")
    assert validation_curve(tmp_path / "none") == ([], [], None)
    single = tmp_path / "single"       # only the final validation (val_every 0): no curve
    single.mkdir()
    (single / "val_log.jsonl").write_text(json.dumps(lines[0]) + "\n")
    rows = [RunRecord(name="a-seed0", dataset="vigor", settings={}, run_dir=str(run)),
            RunRecord(name="b-seed0", dataset="kitti", settings={},
                      run_dir=str(tmp_path / "none")),
            RunRecord(name="c-seed0", dataset="tiny", settings={}, run_dir=str(single))]
    paths = write_learning_curves(rows, tmp_path / "plots")
    assert [p.name for p in paths] == ["learning-vigor.png"] and paths[0].stat().st_size > 0


def test_analysis_table_flags_differences_beyond_the_spread():
    from cross.experiments.results import results_markdown
    def row(label, seed, v):
        return {"name": f"{label}{seed}", "dataset": "d", "settings": {}, "label": label,
                "seed": seed, "metrics": {},
                "analyses": {"a": {"sp": {"rows": {"trained": {"m": v}, "untrained": {"m": 0.0}},
                                           "notes": "n", "figures": []}}}}
    rows = [row("A", 0, 1.0), row("A", 1, 1.2), row("B", 0, 2.0), row("B", 1, 2.2)]
    md = results_markdown({"experiment": "e", "rows": rows})
    assert "| A | trained | 1.100 ± 0.141 (2) |" in md
    assert "| B − A | trained | **+1.000** |" in md       # 1.0 > 0.141 + 0.141
    assert "| B − A | untrained | +0.000 |" in md        # 0 is within a spread of 0
    assert "| A | untrained − trained | **−1.100** |" in md


def test_one_seed_cells_have_no_std_and_no_verdict():
    from cross.experiments.results import results_markdown
    def row(label, seed, v):
        s = {"setting": "s", "loc_median_m": v}
        return {"name": f"{label}{seed}", "dataset": "d", "settings": {}, "label": label,
                "seed": seed, "metrics": {"te": {"by_setting": [s]}},
                "analyses": {"a": {"sp": {"rows": {"r": {"m": v}}, "notes": "", "figures": []}}}}
    md = results_markdown({"experiment": "e", "rows": [row("A", 0, 1.0), row("B", 0, 5.0)]})
    assert "| A | n/a | 1.00 (1) |" in md and "| B | r | 5.000 (1) |" in md   # no "± 0.00"
    assert "- B − A: +4.00 m (spread 0.00 m): one seed, no spread to judge by" in md
    assert "| B − A | r | +4.000 |" in md                  # not bold: nothing to judge by
    assert "centre loc med m" in md and "| n/a |" in md    # a metric no run recorded


def test_analyze_cli(tiny_run, tiny_dataset, tmp_path, capsys):
    from cross.cli import main
    assert main(["analyze", str(tiny_run), "--data", str(tiny_dataset), "--split", "test_same",
                 "--what", "bogus"]) == 2
    err = capsys.readouterr().err
    assert "unknown analysis 'bogus'" in err and "semantics, depth, geometry, oracle" in err
    if not _depth_available():
        pytest.skip("cross/analysis/depth.py is not there yet")
    out = tmp_path / "an"
    assert main(["analyze", str(tiny_run), "--data", str(tiny_dataset), "--split", "test_same",
                 "--what", "depth", "--max-samples", "1", "--out", str(out),
                 "--no-progress"]) == 0
    doc = json.loads((out / "depth-test_same.json").read_text())
    assert doc["analysis"] == "depth" and doc["split"] == "test_same" and doc["max_samples"] == 1
    from cross.train.run_folder import load_run
    best_step = int(load_run(tiny_run, "best")[2]["step"])   # best.pt: the best validation
    assert doc["checkpoint_step"] == best_step and 1 <= best_step <= 12 and doc["time_s"] > 0
    assert all((out / "depth-test_same" / f).is_file() for f in doc["figures"])
    assert f"depth model: abs_rel {doc['rows']['model']['abs_rel']:.3f}" in capsys.readouterr().out


def test_override_through_a_non_mapping_is_one_sentence(tmp_path):
    from simworld.config import load_config

    from cross.train.config import TrainConfig
    with pytest.raises(ConfigError, match="override 'seed.x' goes through 'seed', which is not "
                                          "a mapping"):
        load_config(TrainConfig, ROOT / "scenarios" / "train" / "tiny.yaml", {"seed.x": 1})


def test_relative_paths_resolve_from_the_repository_wherever_it_runs(tmp_path, monkeypatch):
    """Experiment files name scenarios and train configs relative to the repository: they
    resolve there from any working directory."""
    from cross.experiments.plan import resolve_path
    monkeypatch.chdir(tmp_path)
    assert resolve_path("scenarios/tiny.yaml") == ROOT / "scenarios" / "tiny.yaml"
    assert resolve_path("scenarios/tiny.yaml").is_file()


def test_run_record_round_trips_and_names_bad_rows():
    from cross.experiments.record import RunRecord, RunTime
    r = RunRecord(name="a-seed0", dataset="d", settings={"loss.mono_weight": 0.1}, seed=0,
                  x=0.5, metrics={"test_same": {"by_setting": []}}, time=RunTime(train_s=3.0))
    assert RunRecord.from_json(json.loads(json.dumps(r.to_json()))) == r
    assert list(r.to_json())[:3] == ["name", "dataset", "settings"]   # results.json row order
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        RunRecord.from_json(dict(r.to_json(), colour=1), "x/results.json")
