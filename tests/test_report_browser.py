"""The HTML report in a real headless browser (Debian's Chromium): the page loads, every image decodes, every
in-page link has its anchor.  Skipped where no Chromium is installed (`.ci/run` installs it)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from stewart_uq.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (apt-get install chromium)")

# appended to a copy of the report: counts what the browser decoded and resolved, into the DOM it dumps
PROBE = """<script>
window.addEventListener('load', function () {
  var imgs = Array.from(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length;
  var links = Array.from(document.querySelectorAll('a[href^="#"]'));
  var broken = links.filter(function (a) { return !document.getElementById(a.getAttribute('href').slice(1)); });
  var p = document.createElement('pre'); p.id = 'probe';
  p.textContent = 'images=' + imgs.length + ' undecoded=' + bad + ' links=' + links.length +
                  ' broken=' + broken.length + ' figures=' + document.querySelectorAll('h2').length;
  document.body.appendChild(p);
});
</script></body>"""


def _probe(html: Path, tmp: Path) -> dict[str, int]:
    page = tmp / "probe.html"
    page.write_text(html.read_text().replace("</body>", PROBE))
    assert CHROMIUM is not None
    out = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                          "--no-first-run", "--disable-background-networking", "--disable-component-update",
                          "--disable-sync", f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=5000",
                          "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    m = re.search(r"images=(\d+) undecoded=(\d+) links=(\d+) broken=(\d+) figures=(\d+)", out.stdout)
    assert m, f"the probe did not run: {out.stderr[-2000:]}"
    return dict(zip(("images", "undecoded", "links", "broken", "headings"), map(int, m.groups()), strict=True))


def test_reproduction_report_in_a_browser(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet"]) == 0
    r = _probe(out / "report.html", tmp_path)
    # 13 figures (convergence; paths, RMSE and force envelopes per trajectory; Sobol, its convergence and the
    # workspace indices per trajectory) and one contents link per section
    assert r["images"] == 13 and r["undecoded"] == 0, r
    assert r["links"] == r["headings"] >= 7 and r["broken"] == 0, r


def test_study_report_in_a_browser(tmp_path) -> None:  # type: ignore[no-untyped-def]
    study = Path(__file__).resolve().parents[1] / "examples" / "your_robot" / "study.toml"
    out = tmp_path / "run"
    assert main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    r = _probe(out / "report.html", tmp_path)
    assert r["images"] == 5 and r["undecoded"] == 0 and r["broken"] == 0 and r["links"] == r["headings"], r
