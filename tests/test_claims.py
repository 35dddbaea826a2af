"""The claims table: verdicts against hand-computed cases, figures read from experiment rows
(metrics and analyses), the shipped claims file, and `cross summarize --claims`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cross.experiments.claims import ClaimsFile, claims_markdown, load_claims, verdict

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
    with pytest.raises(ConfigError, match="claim id 'ablation-3dga' appears twice"):
        load_claims(p)
