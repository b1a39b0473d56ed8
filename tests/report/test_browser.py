"""The generated report.html in a real browser: headless Chromium (Debian's package).

A copy of the page gets one inline script that, once the page has loaded, writes what
the browser sees (tables, headings, every image's decoded size) into the DOM; Chromium's
``--dump-dom`` prints it. Every table and figure of report.md must be there, and no
image broken (an image that fails to decode has ``naturalWidth == 0``). A screenshot of
the page must decode and not be blank. Skipped where Chromium is absent.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from robosched.io import write_json
from robosched.report import make_report
from robosched.report.instances import collect

CHROMIUM = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser")) if p), None)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (Debian: apt-get install chromium)"
)

PROBE = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var out = {
    tables: document.querySelectorAll("table").length,
    rows: Array.prototype.map.call(document.querySelectorAll("table"), function (t) { return t.rows.length; }),
    headings: Array.prototype.map.call(document.querySelectorAll("h1,h2,h3"), function (h) { return h.textContent; }),
    images: imgs.map(function (i) {
      return {alt: i.alt, complete: i.complete, width: i.naturalWidth, height: i.naturalHeight};
    })
  };
  var pre = document.createElement("pre");
  pre.id = "robosched-probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars"]
    flags += ["--no-first-run", "--allow-file-access-from-files", "--virtual-time-budget=10000"]
    return subprocess.run([CHROMIUM, *flags, *args], capture_output=True, text=True, timeout=90)


def _probe(page: Path, tmp: Path) -> dict:
    probed = tmp / f"probed-{page.name}"
    text = page.read_text(encoding="utf-8")
    assert "</body>" in text
    probed.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    proc = _chromium(f"--user-data-dir={tmp / 'profile'}", "--dump-dom", probed.resolve().as_uri())
    m = re.search(r'<pre id="robosched-probe">(.*?)</pre>', proc.stdout, flags=re.S)
    assert m, (proc.returncode, proc.stdout[-500:], proc.stderr[-1500:])
    return json.loads(html.unescape(m.group(1)))


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("browser-report")
    folder = tmp_path_factory.mktemp("browser-instances")
    inst = collect(["temporal:small-r2:2"], 0)[1]  # CP-SAT proves this one at once
    write_json(folder / f"{inst.name}.json", inst.data)
    specs = [str(folder), "coalition:tiny:1", "transport:tiny:1"]
    make_report(specs, out, methods=["cpsat", "edf", "grp", "fifo"], time_limit=5.0, jobs=0, threads=1)
    return out


def test_every_table_and_figure_renders_in_chromium(report_folder: Path, tmp_path: Path) -> None:
    md = (report_folder / "report.md").read_text(encoding="utf-8")
    md_images = [line for line in md.splitlines() if line.startswith("![")]
    md_tables = [line for line in md.splitlines() if re.fullmatch(r"\|(\s*:?-{3,}:?\s*\|)+", line.strip())]
    md_headings = [line.lstrip("#").strip() for line in md.splitlines() if re.match(r"#{1,3} ", line)]
    assert md_images and md_tables

    seen = _probe(report_folder / "report.html", tmp_path)
    assert seen["tables"] == len(md_tables)
    assert all(n >= 2 for n in seen["rows"]), seen["rows"]  # a header and at least one row each
    assert len(seen["headings"]) == len(md_headings)
    for kind in ("Temporal", "Coalition", "Transport"):
        assert f"{kind} problems" in seen["headings"]
    assert len(seen["images"]) == len(md_images)
    broken = [i for i in seen["images"] if not (i["complete"] and i["width"] > 50 and i["height"] > 50)]
    assert not broken, broken

    # the same images, decoded outside the browser: the embedded bytes are the PNG files
    from PIL import Image

    page = (report_folder / "report.html").read_text(encoding="utf-8")
    embedded = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(embedded) == len(md_images)
    for data, line in zip(embedded, md_images):
        name = line[line.index("](") + 2 : -1]
        raw = base64.b64decode(data)
        assert raw == (report_folder / name).read_bytes(), name
        with Image.open(io.BytesIO(raw)) as img:
            img.load()
            w, h = img.size
        assert (w, h) == next((i["width"], i["height"]) for i in seen["images"] if i["alt"] == _alt(line)), name


def _alt(md_image_line: str) -> str:
    return md_image_line[2 : md_image_line.index("](")]


def test_the_probe_sees_a_broken_image(tmp_path: Path) -> None:
    """The check itself: an image that cannot be decoded is reported as broken."""
    page = tmp_path / "broken.html"
    page.write_text(
        '<!DOCTYPE html><html><body><table><tr><td>x</td></tr></table>'
        '<img alt="broken" src="data:image/png;base64,iVBORw0KGgoAAAAA"></body></html>',
        encoding="utf-8",
    )
    seen = _probe(page, tmp_path)
    assert seen["tables"] == 1
    assert seen["images"] == [{"alt": "broken", "complete": True, "width": 0, "height": 0}]


def test_report_screenshot_is_not_blank(report_folder: Path, tmp_path: Path) -> None:
    shot = tmp_path / "report.png"
    proc = _chromium(
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={shot}",
        "--window-size=1200,2400",
        (report_folder / "report.html").resolve().as_uri(),
    )
    assert shot.exists(), proc.stderr[-1500:]
    from PIL import Image

    with Image.open(shot) as img:
        img = img.convert("L")
        assert img.size == (1200, 2400)
        lo, hi = img.getextrema()
    assert hi - lo > 100  # text and figures on the page, not a blank (or all-black) render
