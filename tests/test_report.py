"""cross report: a self-contained HTML page with the metrics table and embedded PNGs."""

from __future__ import annotations

import base64
import re
import subprocess
import sys


def test_report_of_a_run(tiny_run, tiny_dataset, tmp_path):
    from cross.train.run_folder import evaluate_run
    if not (tiny_run / "metrics-test_same.json").is_file():
        evaluate_run(tiny_run, tiny_dataset, "test_same", progress=False)
    out = tmp_path / "report.html"
    p = subprocess.run([sys.executable, "-m", "cross.cli", "report", str(tiny_run), "--out",
                        str(out), "--samples", "1"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    page = out.read_text()
    assert "median (m)" in page and "ori180_t10_c2f" in page
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(pngs) >= 3                      # loss curve, CDFs, one sample panel
    assert all(base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n" for b in pngs)
    assert "src=\"http" not in page            # self-contained


def test_report_refuses_an_unknown_folder(tmp_path):
    p = subprocess.run([sys.executable, "-m", "cross.cli", "report", str(tmp_path), "--out",
                        str(tmp_path / "r.html")], capture_output=True, text=True)
    assert p.returncode == 2 and "neither a run folder" in p.stderr


def _chromium():
    import pytest

    from cross.experiments.report_browser import find_chromium
    if find_chromium() is None:
        pytest.skip("Chromium is not installed (scripts/setup.sh installs it where apt can)")


def test_report_in_a_real_browser(tiny_run, tiny_dataset, tmp_path):
    """The page as Chromium renders it: every image loads, the metrics tables are there, no
    console error, nothing wider than the window, and a screenshot is written."""
    _chromium()
    from cross.train.run_folder import evaluate_run
    if not (tiny_run / "metrics-test_same.json").is_file():
        evaluate_run(tiny_run, tiny_dataset, "test_same", progress=False)
    out = tmp_path / "report.html"
    p = subprocess.run([sys.executable, "-m", "cross.cli", "report", str(tiny_run), "--out",
                        str(out), "--samples", "1", "--check"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "problem" not in p.stdout
    shot = out.with_suffix(".png")
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from cross.experiments.report_browser import check_report
    c = check_report(out)
    assert c.images >= 3 and c.broken == [] and c.errors == [] and c.metric_tables >= 1


def test_browser_check_sees_broken_images_and_console_errors(tiny_run, tmp_path):
    _chromium()
    from cross.experiments.report import write_report
    from cross.experiments.report_browser import check_report
    page = write_report(tiny_run, tmp_path / "r.html", n_samples=0).read_text()
    bad = tmp_path / "bad.html"
    bad.write_text(page.replace("base64,iVBOR", "base64,AAAA", 1)
                   .replace("</body>", "<script>console.error('boom')</script></body>"))
    c = check_report(bad)
    assert c.broken == ["loss"] and any("boom" in e for e in c.errors)
    assert "broken image: loss" in c.problems
