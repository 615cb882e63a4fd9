"""The report in a real browser (issue 41): headless Chromium opens the committed quick example's
index.html and a study's, and the page must show whole: every image decoded, every link to a local
file there, no console error or uncaught exception, and the main figure and the tables laid out
with a size. The `browser` group (`pytest -m browser`; .ci/run installs Debian's chromium and runs
it). `python tests/test_browser.py` writes docs/quick_report.png, the screenshot the README shows."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "results" / "quick" / "report" / "index.html", ROOT / "results" / "extraction_stability" / "report" / "index.html"]

# Installed first thing in <head>: records console errors and uncaught exceptions from the start.
WATCH = """<script>
window.__errors = [];
const __error = console.error;
console.error = (...args) => { window.__errors.push(args.map(String).join(" ")); __error(...args); };
window.addEventListener("error", e => window.__errors.push(String(e.message || e.target?.src || e.type)), true);
window.addEventListener("unhandledrejection", e => window.__errors.push(String(e.reason)));
</script>"""
# Appended at the end of <body>: after the load event, every collapsed section opened, what shows.
CHECK = """<script>
window.addEventListener("load", () => {
  document.querySelectorAll("details").forEach(d => d.open = true);
  const size = e => { const r = e.getBoundingClientRect(); return [Math.round(r.width), Math.round(r.height)]; };
  const out = {
    images: [...document.images].map(i => [i.getAttribute("src"), i.complete && i.naturalWidth > 0, size(i)]),
    links: [...document.querySelectorAll("a[href]")].map(a => a.getAttribute("href")),
    tables: [...document.querySelectorAll("table")].map(size),
    errors: window.__errors,
  };
  document.body.setAttribute("data-check", JSON.stringify(out));
});
</script></body>"""


def chromium() -> str:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.fail("the browser group needs chromium (apt-get install -y chromium; .ci/run installs it)")
    return browser


def _flags() -> list[str]:
    return ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking", "--disable-sync"]


def shown(page: Path, browser: str) -> dict:
    """What Chromium shows of `page`: a copy beside it (relative links resolve) with the two scripts."""
    probe = page.with_name("_browser_check.html")
    html = page.read_text()
    probe.write_text(html.replace("<head>", "<head>" + WATCH, 1).replace("</body>", CHECK))
    try:
        proc = subprocess.run(
            [browser, *_flags(), "--window-size=1280,2000", "--virtual-time-budget=15000", "--dump-dom", probe.as_uri()],
            capture_output=True,
            text=True,
            timeout=180,
        )
    finally:
        probe.unlink()
    found = re.search(r'data-check="([^"]*)"', proc.stdout)
    assert found, f"the browser did not run the page's check: {proc.stderr[-2000:]}"
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


@pytest.mark.browser
@pytest.mark.parametrize("page", PAGES, ids=[p.parents[1].name for p in PAGES])
def test_a_report_shows_whole_in_chromium(page):
    got = shown(page, chromium())
    assert got["errors"] == [], got["errors"]
    images = {src: (ok, size) for src, ok, size in got["images"]}
    assert images and all(ok for ok, _ in images.values()), [s for s, (ok, _) in images.items() if not ok]
    width, height = images["main.png"][1]
    assert width > 300 and height > 150  # the main figure laid out at a readable size
    assert got["tables"] and all(w > 0 and h > 0 for w, h in got["tables"])  # every table shows (collapsed ones opened)
    local = [href for href in got["links"] if not urlparse(href).scheme and not href.startswith("#")]
    missing = [href for href in local if not (page.parent / unquote(href.split("#")[0])).exists()]
    assert local and missing == [], missing


@pytest.mark.browser
def test_the_check_sees_a_missing_image_a_broken_link_and_a_script_error(tmp_path):
    page = tmp_path / "index.html"
    shutil.copy(PAGES[0].parent / "main.png", tmp_path / "main.png")
    page.write_text(
        "<html><head></head><body><img src='main.png'><img src='gone.png'><a href='nowhere.pdf'>x</a>"
        "<table><tr><td>1</td></tr></table><script>console.error('boom'); undefined_function();</script></body></html>"
    )
    got = shown(page, chromium())
    assert dict((s, ok) for s, ok, _ in got["images"]) == {"main.png": True, "gone.png": False}
    assert "nowhere.pdf" in got["links"] and not (tmp_path / "nowhere.pdf").exists()
    assert any("boom" in e for e in got["errors"]) and any("undefined_function" in e for e in got["errors"])


def screenshot(page: Path, out: Path) -> None:
    """A full-width screenshot of the page as Chromium draws it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    command = [chromium(), *_flags(), "--window-size=1280,2400", f"--screenshot={out}", page.as_uri()]
    subprocess.run(command, check=True, capture_output=True, timeout=180)


if __name__ == "__main__":
    screenshot(PAGES[0], ROOT / "docs" / "quick_report.png")
    print(ROOT / "docs" / "quick_report.png", file=sys.stderr)
