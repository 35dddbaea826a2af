"""cross report: a self-contained HTML page with the metrics table and embedded PNGs."""

from __future__ import annotations

import base64
import re
import subprocess
import sys


def test_report_of_a_run(tiny_run, tiny_dataset, tmp_path):
    from cross.evaluation.runner import evaluate_run
    if not (tiny_run / "metrics-test_same.json").is_file():
        evaluate_run(tiny_run, tiny_dataset, "test_same", progress=False)
    out = tmp_path / "report.html"
    p = subprocess.run([sys.executable, "-m", "cross.cli", "report", str(tiny_run), "--out",
                        str(out), "--samples", "1"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    page = out.read_text()
    assert "loc_median_m" in page and "ori180_t10_c2f" in page
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(pngs) >= 3                      # loss curve, CDFs, one sample panel
    assert all(base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n" for b in pngs)
    assert "src=\"http" not in page            # self-contained


def test_report_refuses_an_unknown_folder(tmp_path):
    p = subprocess.run([sys.executable, "-m", "cross.cli", "report", str(tmp_path), "--out",
                        str(tmp_path / "r.html")], capture_output=True, text=True)
    assert p.returncode == 2 and "neither a run folder" in p.stderr
