"""Issue 20, one page frame: every command's report.html, opened in headless Chromium.

Each report (made through the CLI by the ``reports`` fixture, names hostile) is loaded by the
browser with a probe script added to a copy of the page: every image must decode (naturalWidth > 0)
and be embedded, every link must resolve (an anchor to an element of the page, a file next to it;
an offline report has no web links), no error may reach the console, and the page's heading must
show the plant's name exactly as typed (the Markdown and HTML markup in it stays text). A screenshot
of each report is written to ``$HIGS_REPORT_SCREENSHOTS`` (CI keeps them as artifacts) or the
test's temporary folder.

Chromium is the Debian package ``chromium`` (``.ci/run`` installs it). Without it the test is
skipped on a workstation and fails in CI (``CI`` set), so CI never passes without running it.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from tests.report.conftest import CASES, DATA_FILE, FRD_NAME, PLANT_NAME, SISO_NAME

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
         "--enable-logging=stderr", "--v=0"]

# Runs before the page's own content: records errors (script errors, resources that fail to load,
# console.error/warn) and, once the page has loaded, writes what it found into the DOM as JSON.
PROBE = """<script>
window.__higsErrors = [];
window.addEventListener("error", e => __higsErrors.push(String(e.message || (e.target && (e.target.src || e.target.href)))), true);
window.addEventListener("unhandledrejection", e => __higsErrors.push(String(e.reason)));
for (const level of ["error", "warn"]) {
  const orig = console[level];
  console[level] = (...a) => { __higsErrors.push(level + ": " + a.join(" ")); orig.apply(console, a); };
}
window.addEventListener("load", () => {
  const out = {
    title: document.title,
    h1: [...document.querySelectorAll("h1")].map(h => h.textContent),
    images: [...document.images].map(i => ({alt: i.alt, src: i.getAttribute("src").slice(0, 30),
                                            width: i.naturalWidth, height: i.naturalHeight})),
    links: [...document.querySelectorAll("a[href]")].map(a => ({href: a.getAttribute("href"), url: a.href,
      target: a.getAttribute("href").startsWith("#") ? !!document.getElementById(decodeURIComponent(a.hash.slice(1))) : null})),
    height: document.documentElement.scrollHeight,
    errors: __higsErrors,
  };
  const pre = document.createElement("pre");
  pre.id = "higs-probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""

NAMES = {"certify": PLANT_NAME, "certify-frd": FRD_NAME, "loop": SISO_NAME, "design": PLANT_NAME,
         "simulate": PLANT_NAME, "freq": PLANT_NAME, "freq-open": PLANT_NAME, "fit": DATA_FILE}


@pytest.fixture(scope="session")
def chromium() -> str:
    """The browser (before the reports are made: a skip costs nothing)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed: CI must install the Debian package `chromium` (.ci/run)")
        pytest.skip("chromium is not installed (apt-get install chromium); CI runs this test")
    return exe


def _browse(exe: str, profile: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=180)


def _probe(exe: str, profile: Path, page: Path) -> dict:
    copy = page.with_name(".probe." + page.name)  # same folder: relative links resolve as in the page
    text = page.read_text(encoding="utf-8")
    assert text.count("<head>") == 1
    copy.write_text(text.replace("<head>", "<head>\n" + PROBE, 1), encoding="utf-8")
    try:
        p = _browse(exe, profile, "--window-size=1200,900", "--virtual-time-budget=10000", "--dump-dom", copy.as_uri())
    finally:
        copy.unlink()
    m = re.search(r'<pre id="higs-probe">(.*?)</pre>', p.stdout, re.S)
    assert m, f"the probe did not run:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    found = json.loads(html.unescape(m.group(1)))
    found["console"] = [line for line in p.stderr.splitlines() if ":CONSOLE" in line]
    return found


@pytest.fixture(scope="module")
def screenshots(tmp_path_factory) -> Path:
    d = os.environ.get("HIGS_REPORT_SCREENSHOTS")
    out = Path(d) if d else tmp_path_factory.mktemp("screenshots")
    out.mkdir(parents=True, exist_ok=True)
    return out


@pytest.mark.parametrize("key", sorted(k for k, c in CASES.items() if c.html))
def test_report_opens_clean_in_chromium(chromium, reports, key, screenshots, tmp_path):
    exe = chromium
    run = reports[key]
    assert run.returncode in (0, 1), run.stderr
    page = run.folder / "report.html"
    md = (run.folder / "report.md").read_text(encoding="utf-8")
    found = _probe(exe, tmp_path / "profile", page)

    assert found["errors"] == [] and found["console"] == [], (found["errors"], found["console"])
    shown = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)  # every image report.md shows is in the page
    assert len(found["images"]) == len(shown) > 0, (found["images"], shown)
    for img in found["images"]:
        assert img["src"].startswith("data:image/png;base64,"), img  # embedded: the page stands alone
        assert img["width"] > 0 and img["height"] > 0, f"image {img['alt']!r} does not decode"
    for link in found["links"]:
        url = urlparse(link["url"])
        if link["href"].startswith("#"):
            assert link["target"], f"broken anchor {link['href']}"
        else:
            assert url.scheme == "file", f"web link in an offline report: {link['href']}"
            assert Path(unquote(url.path)).exists(), f"broken link {link['href']}"
    assert NAMES[key] in found["h1"][0], found["h1"]  # markup in the name stays text
    assert NAMES[key] in found["title"], found["title"]

    shot = screenshots / f"{key}.png"
    height = max(600, min(int(found["height"]) + 40, 16000))
    p = _browse(exe, tmp_path / "profile", f"--window-size=1200,{height}", f"--screenshot={shot}", page.as_uri())
    assert shot.is_file() and shot.stat().st_size > 10_000, p.stderr[-2000:]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    assert mpimg.imread(shot).shape[:2] == (height, 1200)
