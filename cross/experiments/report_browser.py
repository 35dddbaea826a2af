"""Open a `cross report` page in headless Chromium as a person would, and say what is wrong.

    from cross.experiments.report_browser import check_report
    result = check_report("report.html", screenshot="report.png")
    result.problems            # [] when every image loaded, the metrics table is there and
                               # the page logged no error

A copy of the page gets a probe script as the first thing in <head>: it records uncaught
errors and console.error / console.warn calls from the start, and on `load` checks every <img>
(complete with a natural size: a broken data URI fails here) and counts the metric tables. The
copy is loaded with `--dump-dom`; the probe's verdict is read back from the dumped DOM. A second
run takes the screenshot of the original page. Chromium is Debian's `chromium` package
(scripts/setup.sh installs it when apt is available); `find_chromium()` is None without it.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

PROBE = """<script>
(function () {
  var errors = [];
  window.addEventListener('error', function (e) { errors.push('error: ' + e.message); });
  ['error', 'warn'].forEach(function (level) {
    var orig = console[level];
    console[level] = function () {
      errors.push(level + ': ' + Array.prototype.join.call(arguments, ' '));
      return orig.apply(console, arguments);
    };
  });
  window.addEventListener('load', function () {
    var imgs = Array.prototype.slice.call(document.images);
    var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                     .map(function (i) { return i.alt || i.src.slice(0, 40); });
    var verdict = {images: imgs.length, broken: broken, errors: errors,
                   metric_tables: document.querySelectorAll('table.metrics').length,
                   width: document.documentElement.scrollWidth,
                   height: document.documentElement.scrollHeight};
    document.documentElement.setAttribute('data-probe', JSON.stringify(verdict));
  });
})();
</script>"""
_PROBED = re.compile(r'data-probe="([^"]*)"')
WINDOW = (1280, 2400)


@dataclass
class BrowserCheck:
    """What Chromium saw: image count, broken images (alt texts), console errors, metric
    tables, the page size in CSS pixels and the screenshot path."""
    images: int
    broken: list[str]
    errors: list[str]
    metric_tables: int
    width: int
    height: int
    screenshot: Path | None = None
    problems: list[str] = field(default_factory=list)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(browser: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             "--hide-scrollbars", "--no-first-run", "--disable-extensions",
             f"--window-size={WINDOW[0]},{WINDOW[1]}"]
    with tempfile.TemporaryDirectory() as profile:   # a fresh profile: nothing cached
        return subprocess.run([browser, *flags, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)


def check_report(page: str | Path, screenshot: str | Path | None = None,
                 timeout: float = 120.0) -> BrowserCheck:
    """Load `page` in headless Chromium; see the module docstring. Raises RuntimeError if
    Chromium is missing or its output holds no verdict."""
    browser = find_chromium()
    if browser is None:
        raise RuntimeError("no Chromium found (install Debian's 'chromium' package).")
    page = Path(page).resolve()
    text = page.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        probed = Path(tmp) / page.name
        probed.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
        r = _run(browser, ["--virtual-time-budget=15000", "--dump-dom", probed.as_uri()],
                 timeout)
    m = _PROBED.search(r.stdout)
    if m is None:
        raise RuntimeError(f"Chromium gave no verdict for {page} (exit {r.returncode}): "
                           f"{r.stderr.strip().splitlines()[-1:] or ''}")
    v = json.loads(html.unescape(m.group(1)))
    check = BrowserCheck(v["images"], v["broken"], v["errors"], v["metric_tables"], v["width"],
                         v["height"])
    if screenshot is not None:
        shot = Path(screenshot).resolve()
        _run(browser, [f"--screenshot={shot}", page.as_uri()], timeout)
        check.screenshot = shot if shot.is_file() else None
    check.problems = ([f"broken image: {b}" for b in check.broken] + check.errors
                      + (["no metrics table"] if check.metric_tables == 0 else [])
                      + (["no image"] if check.images == 0 else [])
                      + ([f"page wider than the window ({check.width} px)"]
                         if check.width > WINDOW[0] else [])
                      + (["no screenshot"] if screenshot is not None and
                         check.screenshot is None else []))
    return check
