"""The claims table: verdicts against hand-computed cases, figures read from experiment rows
(metrics and analyses), the shipped claims file, and `cross summarize --claims`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cross.experiments.claims import (ClaimsFile, bound_verdict, claims_markdown, load_claims,
                                      verdict)

from conftest import ROOT


@pytest.mark.parametrize("before,after,paper,want", [
    ((8.0, 0.5, 3), (4.0, 0.5, 3), (8.2, 4.1), "holds"),                      # -4 vs -4.1
    ((8.0, 0.5, 3), (7.0, 0.2, 3), (8.2, 4.1), "holds in order, not in size"),  # -1 vs -4.1
    ((8.0, 0.5, 3), (9.0, 0.2, 3), (8.2, 4.1), "does not hold"),
    ((8.0, 0.5, 3), (7.5, 0.2, 3), (8.2, 4.1), "inconclusive (spread overlaps)"),  # 0.5 <= 0.7
    ((8.0, 0.0, 1), (4.0, 0.0, 3), (8.2, 4.1), "inconclusive (one seed)"),
    ((0.4, 0.02, 3), (0.8, 0.05, 3), (0.183, 0.792), "holds"),               # +0.4 vs +0.609
])
def test_verdicts(before, after, paper, want):
    assert verdict(before, after, *paper) == want


@pytest.mark.parametrize("before,after,paper,better,want", [
    # paper 2.86 -> 3.24: +13.3 %, bound 26.6 %
    ((6.0, 0.3, 3), (7.5, 0.3, 3), (2.86, 3.24), "lower", "holds"),            # +25 %
    ((6.0, 0.3, 3), (5.0, 0.3, 3), (2.86, 3.24), "lower", "holds"),            # an improvement
    ((6.0, 0.3, 3), (9.0, 0.3, 3), (2.86, 3.24), "lower", "does not hold"),    # +50 % - 10 % > 26.6 %
    ((6.0, 0.6, 3), (8.0, 0.6, 3), (2.86, 3.24), "lower", "inconclusive (spread overlaps)"),  # 33-20 %
    ((6.0, 0.3, 1), (9.0, 0.3, 3), (2.86, 3.24), "lower", "inconclusive (one seed)"),
    # the paper's change is an improvement (2.34 -> 2.25): the 10 % floor is the bound
    ((4.0, 0.1, 3), (4.3, 0.1, 3), (2.34, 2.25), "lower", "holds"),            # +7.5 %
    ((4.0, 0.1, 3), (5.0, 0.1, 3), (2.34, 2.25), "lower", "does not hold"),    # +25 % - 5 %
    # higher is better (a recall): 80 -> 76 is a 5 % cost, bound 10 %; 80 -> 60 is 25 %
    ((80.0, 1.0, 3), (76.0, 1.0, 3), (80.0, 78.0), "higher", "holds"),
    ((80.0, 1.0, 3), (60.0, 1.0, 3), (80.0, 78.0), "higher", "does not hold"),
])
def test_bound_verdicts(before, after, paper, better, want):
    assert bound_verdict(before, after, *paper, better) == want


def _row(label, seed, loc_mean, analyses=None):
    return {"name": f"{label}-seed{seed}", "label": label, "settings": {}, "dataset": "vigor-like",
            "seed": seed,
            "metrics": {"test_same": {"by_setting": [
                {"setting": "ori180_t20_exhaustive", "loc_mean_m": loc_mean},
                {"setting": "ori0_t20_c2f", "loc_mean_m": 99.0}]}},
            "analyses": analyses or {}}


def _claims(**measure) -> ClaimsFile:
    m = {"experiment": "ablation", "dataset": "vigor-like", "setting": "ori180_t20_exhaustive",
         "metric": "loc_mean_m", **measure}
    return ClaimsFile.model_validate({"claims": [{
        "id": "c1", "words": "SAM helps", "table": "tab:ablation", "measure": m,
        "before": {"label": "3dga", "name": "+3DGA", "paper": 8.2},
        "after": {"label": "3dga+sam", "name": "+SAM", "paper": 4.09},
        "why": "oracle gives {explain}",
        "explain": {"experiment": "oracle", "dataset": "vigor-like", "analysis": "oracle",
                    "row": "semantics", "metric": "loc_median_m", "label": "default"}}]})


def test_figures_come_from_the_rows():
    rows = [_row("3dga", s, v) for s, v in enumerate([8.0, 9.0, 7.0])]
    rows += [_row("3dga+sam", s, v) for s, v in enumerate([4.0, 4.5, 3.5])]
    oracle = [_row("default", s, 0, {"oracle": {"test_same": {"rows": {
        "semantics": {"loc_median_m": v}}}}}) for s, v in enumerate([0.9, 1.1])]
    md = claims_markdown(_claims(), {"ablation": {"rows": rows}, "oracle": {"rows": oracle}},
                         "c.yaml")
    # means 8.0 ± 1.0 and 4.0 ± 0.5 (sample std over 3 seeds): -4.0 against the paper's -4.11
    assert "+3DGA 8.000 ± 1.000 (3) m → +SAM 4.000 ± 0.500 (3) m" in md
    assert "**holds**" in md and "oracle gives 1.000 ± 0.141 (2) m" in md
    assert "Tally: holds: 1" in md
    md = claims_markdown(_claims(), {}, "c.yaml")
    assert "**not run**" in md and "run `ablation`" in md


def test_sides_searched_with_different_code_are_not_compared():
    """Parts of one experiment evaluated before and after a search change (rows' search
    versions differ) give no verdict on a localization measure; an analysis measure, which
    does not search, is judged all the same."""
    rows = [dict(_row("3dga", s, v), search_version=None) for s, v in enumerate([8.0, 9.0, 7.0])]
    rows += [dict(_row("3dga+sam", s, v), search_version=2)
             for s, v in enumerate([4.0, 4.5, 3.5])]
    md = claims_markdown(_claims(), {"ablation": {"rows": rows}}, "c.yaml")
    assert "**inconclusive (searched with different code)**" in md
    assert "+3DGA 8.000 ± 1.000 (3) m → +SAM 4.000 ± 0.500 (3) m" in md   # figures still shown
    for r in rows:
        r["analyses"] = {"semantics": {"test_same": {"rows": {"trained": {
            "r1_g2s": 0.3 if r["label"] == "3dga" else 0.6}}}}}
    sem = _claims(analysis="semantics", row="trained", metric="r1_g2s")
    md = claims_markdown(sem, {"ablation": {"rows": rows}}, "c.yaml")
    assert "searched with different code)**" not in md and "**inconclusive (spread" not in md


def test_analysis_measures_and_sides_with_their_own_rows():
    rows = [_row("weak_2dof", s, 0, {"depth": {"test_same": {"rows": {
        "model": {"abs_rel": m}, "mono_prior": {"abs_rel": p}}}}})
        for s, (m, p) in enumerate([(0.20, 0.30), (0.22, 0.29), (0.21, 0.31)])]
    claims = ClaimsFile.model_validate({"claims": [{
        "id": "d", "words": "depth beats the prior", "table": "tab:kitti-depth", "unit": "",
        "measure": {"experiment": "structure", "dataset": "vigor-like", "analysis": "depth",
                    "metric": "abs_rel"},
        "before": {"label": "weak_2dof", "row": "mono_prior", "name": "prior", "paper": 0.285},
        "after": {"label": "weak_2dof", "row": "model", "name": "CROSS", "paper": 0.235}}]})
    md = claims_markdown(claims, {"structure": {"rows": rows}}, "c.yaml")
    assert "prior 0.300 ± 0.010 (3)" in md and "CROSS 0.210 ± 0.010 (3)" in md
    assert "**holds**" in md        # -0.09 against -0.05: within 2x


def test_shipped_claims_file_loads_and_names_shipped_experiments():
    claims = load_claims(ROOT / "scenarios" / "claims" / "cross-paper.yaml")
    shipped = {p.stem for p in (ROOT / "scenarios" / "experiments").glob("*.yaml")}
    assert len(claims.claims) >= 10
    for c in claims.claims:
        assert c.measure.experiment in shipped, c.id
        assert c.explain is None or c.explain.experiment in shipped, c.id


def test_summarize_claims_cli(tmp_path):
    exp = tmp_path / "ablation"
    rows = []
    for label, vals in (("3dga", [8.0, 9.0, 7.0]), ("3dga+sam", [4.0, 4.5, 3.5])):
        for s, v in enumerate(vals):
            run = exp / "runs" / f"{label}-seed{s}"
            run.mkdir(parents=True)
            (run / "done.json").write_text("{}")
            rows.append(dict(_row(label, s, v), name=f"{label}-seed{s}",
                             run_rel=f"runs/{label}-seed{s}"))
    (exp / "results.json").write_text(json.dumps({"experiment": "ablation", "rows": rows,
                                                  "complete": True}))
    cf = tmp_path / "claims.yaml"
    import yaml
    cf.write_text(yaml.safe_dump(json.loads(_claims().model_dump_json())))
    out = tmp_path / "claims.md"
    r = subprocess.run([sys.executable, "-m", "cross.cli", "summarize", str(exp), "--claims",
                        str(cf), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "**holds**" in text and "oracle gives n/a" in text
    assert f"Generated by `cross summarize {exp} --claims {cf} --out {out}`" in text
    assert "+3DGA 8.000 ± 1.000 (3) m → +SAM 4.000 ± 0.500 (3) m" in text
    # the table's ladder picture, linked below the claims
    assert "![tab:ablation](claims/tab-ablation.png)" in text
    assert (tmp_path / "claims" / "tab-ablation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_claims_of_one_measure_chain_into_one_ladder():
    """tab:ablation's three consecutive claims on the mean error are one ladder of four rows,
    in order, each with the paper's figure and the testbed's seeds; another metric or another
    table is a ladder of its own, and a ladder nothing measured is left out."""
    from cross.experiments.claims import ladders

    def claim(i, a, b, metric="loc_mean_m", table="tab:ablation"):
        return {"id": f"c{i}", "words": "w", "table": table,
                "measure": {"experiment": "ablation", "dataset": "vigor-like",
                            "setting": "ori180_t20_exhaustive", "metric": metric},
                "before": {"label": a[0], "name": a[1], "paper": a[2]},
                "after": {"label": b[0], "name": b[1], "paper": b[2]}}
    base, ga, sam, cr = (("baseline", "baseline", 10.7), ("3dga", "+3DGA", 8.2),
                         ("3dga+sam", "+SAM", 4.09), ("cross", "CROSS", 2.34))
    claims = ClaimsFile.model_validate({"claims": [
        claim(1, base, ga), claim(2, ga, sam), claim(3, sam, cr),
        claim(4, sam, cr, metric="ori_mean_deg"), claim(5, base, cr, table="tab:other")]})
    rows = [_row(label, s, v) for label, vals in (("baseline", [12.0, 11.0]), ("3dga", [6.0]),
                                                  ("cross", [5.0, 4.0, 6.0]))
            for s, v in enumerate(vals)]
    got = ladders(claims, {"ablation": {"rows": rows}})
    assert set(got) == {"tab:ablation", "tab:other"}
    (what, rungs), = got["tab:ablation"]      # ori_mean_deg: no row measured it
    assert what.startswith("loc_mean_m (m): ablation")
    assert [(r.name, r.paper, r.values) for r in rungs] == [
        ("baseline", 10.7, [12.0, 11.0]), ("+3DGA", 8.2, [6.0]), ("+SAM", 4.09, []),
        ("CROSS", 2.34, [5.0, 4.0, 6.0])]
    assert [r.name for r in got["tab:other"][0][1]] == ["baseline", "CROSS"]
    assert ladders(claims, {}) == {}


def test_duplicate_claim_ids_are_one_sentence(tmp_path):
    import yaml

    from simworld.config import ConfigError
    doc = yaml.safe_load((ROOT / "scenarios" / "claims" / "cross-paper.yaml").read_text())
    doc["claims"].append(doc["claims"][0])
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=f"claim id '{doc['claims'][0]['id']}' appears twice"):
        load_claims(p)


def test_same_runs_at_two_settings_are_judged_on_the_per_seed_change():
    """Known vs unknown orientation of one row: seeds 4 / 6 / 8 m known and 5 / 7 / 9 m
    unknown differ by exactly +1 m each, so the spread is that change's std (0), not the sum
    of the sides' stds (4 m): +1 m on 6 m is +16.7 %, within twice the paper's +12.5 %."""
    rows = []
    for s, (known, unknown) in enumerate([(4.0, 5.0), (6.0, 7.0), (8.0, 9.0)]):
        rows.append({"name": f"default-seed{s}", "label": "default", "settings": {},
                     "dataset": "vigor-like", "seed": s, "analyses": {},
                     "metrics": {"test_cross": {"by_setting": [
                         {"setting": "ori180_t20_c2f", "loc_mean_m": unknown},
                         {"setting": "ori0_t20_c2f", "loc_mean_m": known}]}}})
    claim = {"id": "k", "words": "orientation costs little", "table": "tab:vigor-full",
             "kind": "bound",
             "measure": {"experiment": "recipe-full", "dataset": "vigor-like",
                         "split": "test_cross", "metric": "loc_mean_m"},
             "before": {"label": "default", "setting": "ori0_t20_c2f", "name": "known",
                        "paper": 2.0},
             "after": {"label": "default", "setting": "ori180_t20_c2f", "name": "unknown",
                       "paper": 2.25}}
    md = claims_markdown(ClaimsFile.model_validate({"claims": [claim]}),
                         {"recipe-full": {"rows": rows}}, "c.yaml")
    assert "known 6.000 ± 2.000 (3) m → unknown 7.000 ± 2.000 (3) m; change per seed +1 ± 0 m" in md
    assert "**holds**" in md and "*(bound)*" in md
    # as a direction claim: paired, +1 m is beyond its spread (0) and 4x the paper's +0.25 m;
    # the same figures as two different rows (not paired) are within the stds' sum (4 m)
    change = dict(claim, kind="change")
    md = claims_markdown(ClaimsFile.model_validate({"claims": [change]}),
                         {"recipe-full": {"rows": rows}}, "c.yaml")
    assert "**holds in order, not in size**" in md
    rows2 = [dict(r, label="a" if i < 3 else "b") for i, r in enumerate(rows + rows)]
    claim2 = dict(change, before=dict(claim["before"], label="a"),
                  after=dict(claim["after"], label="b"))
    md2 = claims_markdown(ClaimsFile.model_validate({"claims": [claim2]}),
                          {"recipe-full": {"rows": rows2}}, "c.yaml")
    assert "**inconclusive (spread overlaps)**" in md2 and "change per seed" not in md2
