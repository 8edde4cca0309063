"""The report in a real browser: headless Chromium loads the page from disk with the network
off and every image must decode and every table must be there.

Skipped (with the reason) where Debian's ``chromium`` is not installed; ``.ci/run`` installs it.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image

from .test_report import pipeline_workdir, run

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists()
                                        else None)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="headless Chromium not found (install Debian's `chromium`, as "
    ".ci/run does, to run the browser test)")

# Appended to a copy of the page: after load, the title says which images decoded and which
# tables have rows, read back from the dumped DOM.
PROBE = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.map.call(document.images, function (i) {
    return {w: i.naturalWidth, h: i.naturalHeight, ok: i.complete && i.naturalWidth > 0}; });
  var tables = {};
  Array.prototype.forEach.call(document.querySelectorAll("table"), function (t) {
    tables[t.id] = t.tBodies[0].rows.length; });
  document.title = "PROBE" + JSON.stringify({imgs: imgs, tables: tables});
});
</script>"""


def chromium(*args: str, profile: Path) -> subprocess.CompletedProcess:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}",
           "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    study, w = pipeline_workdir(tmp_path_factory)
    out = tmp_path_factory.mktemp("browser") / "index.html"
    r = run("report", "--study", study, "--workdir", w, "--out", out)
    assert r.exit_code == 0, r.output
    return out


def test_tables_and_images_render(page, tmp_path):
    probed = tmp_path / "probed.html"
    probed.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"),
                      encoding="utf-8")
    r = chromium("--dump-dom", probed.as_uri(), profile=tmp_path / "profile")
    assert r.returncode == 0, r.stderr[-2000:]
    m = re.search(r"<title>PROBE(.*?)</title>", r.stdout, re.S)
    assert m, "the page's load handler did not run: " + r.stdout[:500]
    info = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert len(info["imgs"]) == 7 and all(i["ok"] and i["w"] > 300 for i in info["imgs"])
    for tid in ("table-1", "table-2", "table-3", "table-sindy-coefficients",
                "table-provenance"):
        assert info["tables"].get(tid, 0) >= 2, tid


def test_screenshot_is_not_blank(page, tmp_path):
    shot = tmp_path / "shot.png"
    r = chromium(f"--screenshot={shot}", "--window-size=1200,2400", page.as_uri(),
                 profile=tmp_path / "profile")
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    im = Image.open(shot).convert("L")
    lo, hi = im.getextrema()
    assert im.size == (1200, 2400) and hi - lo > 200  # text and figures, not an empty page
