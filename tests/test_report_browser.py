"""report.html in a real browser: headless Chromium renders it, and the figures and the verdict
table must be on screen, not only in the file.

Three renderings of one run's report: the DOM after load (a copy of the page with a probe script
that writes every image's natural size and every element's box into the page, then
``--dump-dom``), a screenshot of the report as written, and a screenshot of the same page with the
images removed. Checks: every figure decoded (naturalWidth > 0) and laid out with a size; the
verdict banner is drawn in the verdict's colour; the criteria table is there with one row per
criterion and ink on screen; where the first figure sits the screenshot is not blank and differs
from the rendering without images.

Chromium is Debian's ``chromium`` package (.ci/run installs it). Without it the test is skipped,
unless TRIROTOR_REQUIRE_BROWSER is set (CI sets it), and then it fails.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import Simulator
from trirotor.outputs.report import write_outputs
from trirotor.spec.scenario import load_scenario

# Headless Chromium starts for each check: the slow tier (CI runs it, with TRIROTOR_REQUIRE_BROWSER=1);
# the fast siblings are tests/test_report.py's checks of the same report.html as a file.
pytestmark = pytest.mark.slow

SCENARIO = """
kind = "trirotor.scenario"
name = "browser_check"
duration = 0.9
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "smc_tde"
[reference.psi]
type = "sine"
amplitude = 0.2
frequency = 0.5
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = 100.0
[[criteria]]
metric = "max_error"
axis = "theta"
max = 1e-12
description = "cannot be met: the verdict is FAIL"
"""

FAIL_RGB = (0xC6, 0x28, 0x28)  # .verdict.fail in report._CSS
WIDTH = 1200

PROBE = """<script>
window.addEventListener("load", function () {
  function box(el) { var r = el.getBoundingClientRect();
    return {x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height}; }
  var out = {images: [], verdict: null, criteria: null, rows: 0};
  document.querySelectorAll("img").forEach(function (img) {
    out.images.push({id: img.id, naturalWidth: img.naturalWidth, naturalHeight: img.naturalHeight,
                     complete: img.complete, box: box(img)}); });
  var v = document.getElementById("verdict"); if (v) out.verdict = {box: box(v), text: v.textContent};
  var t = document.getElementById("criteria");
  if (t) { out.criteria = box(t); out.rows = t.querySelectorAll("tr").length; }
  var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium() -> str | None:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None and Path("/usr/bin/chromium").is_file():
        found = "/usr/bin/chromium"
    return found


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = _chromium()
    if exe is None:
        if os.environ.get("TRIROTOR_REQUIRE_BROWSER"):
            pytest.fail("TRIROTOR_REQUIRE_BROWSER is set but chromium is not installed "
                        "(apt-get install chromium)")
        pytest.skip("chromium is not installed (set TRIROTOR_REQUIRE_BROWSER=1 to make this a failure)")
    return exe


def _run_chromium(exe: str, profile: Path, page: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-extensions", "--hide-scrollbars", "--force-device-scale-factor=1",
           f"--user-data-dir={profile}", *args, page.as_uri()]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"chromium failed ({done.returncode}): {done.stderr[-2000:]}"
    return done


def _screenshot(exe: str, tmp: Path, page: Path, height: int, tag: str) -> np.ndarray:
    from matplotlib.image import imread

    png = tmp / f"{tag}.png"
    _run_chromium(exe, tmp / f"profile-{tag}", page, f"--screenshot={png}", f"--window-size={WIDTH},{height}")
    img = imread(png)[:, :, :3]  # floats in [0, 1]
    assert img.shape[:2] == (height, WIDTH)
    return img


@pytest.fixture(scope="module")
def rendered(chromium: str, tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("browser")
    src = tmp / "browser_check.toml"
    src.write_text(textwrap.dedent(SCENARIO), encoding="utf-8")
    with Simulator() as sim:
        result = evaluate(sim, load_scenario(src))
        outdir = write_outputs(result, tmp / "out" / "browser_check", fmu_path=sim.plant.fmu_path)
    page = outdir / "report.html"
    text = page.read_text(encoding="utf-8")
    probe_page = tmp / "probe.html"
    probe_page.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = _run_chromium(chromium, tmp / "profile-dom", probe_page, "--virtual-time-budget=10000",
                        "--dump-dom", f"--window-size={WIDTH},2400").stdout
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, flags=re.S)
    assert found, "the probe did not run: no load event in the dumped DOM"
    import html

    probe = json.loads(html.unescape(found.group(1)))
    first = probe["images"][0]["box"] if probe["images"] else {"y": 0, "h": 0}
    height = int(min(max(2400, first["y"] + first["h"] + 40), 9000))
    bare = tmp / "no_images.html"
    bare.write_text(re.sub(r"<img [^>]*>", "", text), encoding="utf-8")
    return {"result": result, "probe": probe, "height": height,
            "shot": _screenshot(chromium, tmp, page, height, "report"),
            "bare": _screenshot(chromium, tmp, bare, height, "bare")}


def _region(img: np.ndarray, box: dict) -> np.ndarray:
    x0, y0 = int(box["x"]) + 2, int(box["y"]) + 2
    x1, y1 = int(box["x"] + box["w"]) - 2, int(box["y"] + box["h"]) - 2
    assert x1 > x0 and y1 > y0 and y1 <= img.shape[0], f"box {box} not inside the screenshot"
    return img[y0:y1, x0:x1]


def test_every_figure_is_decoded_and_laid_out(rendered: dict) -> None:
    images = rendered["probe"]["images"]
    assert [i["id"] for i in images] == [f"fig-{n}" for n in (
        "disturbance", "angles", "tracking_error", "torques", "thrusts", "sliding_surface", "h_hat")]
    for img in images:
        assert img["complete"] and img["naturalWidth"] > 300 and img["naturalHeight"] > 200, img
        assert img["box"]["w"] > 300 and img["box"]["h"] > 200, img


def test_the_verdict_is_drawn_first_in_its_colour(rendered: dict) -> None:
    probe = rendered["probe"]
    verdict = probe["verdict"]
    assert verdict["text"].startswith("FAIL: 1 of 2 criteria met")
    assert verdict["box"]["y"] < probe["criteria"]["y"] < probe["images"][0]["box"]["y"]
    banner = _region(rendered["shot"], verdict["box"]) * 255
    near = np.all(np.abs(banner - np.array(FAIL_RGB)) < 12, axis=-1)
    assert near.mean() > 0.6, f"only {near.mean():.0%} of the banner has the FAIL colour"
    assert (banner.min(axis=-1) > 200).mean() > 0.005  # the white text on it


def test_the_criteria_table_is_on_screen(rendered: dict) -> None:
    probe = rendered["probe"]
    assert probe["rows"] == 1 + len(rendered["result"].verdicts)
    table = _region(rendered["shot"], probe["criteria"])
    ink = (table.max(axis=-1) < 0.6).mean()
    assert ink > 0.02, f"the criteria table region is nearly blank ({ink:.1%} dark pixels)"


def test_the_first_figure_is_painted_where_it_sits(rendered: dict) -> None:
    box = rendered["probe"]["images"][0]["box"]
    shot, bare = _region(rendered["shot"], box), _region(rendered["bare"], box)
    assert shot.std() > 0.05, "the figure's area is blank"
    assert (shot.max(axis=-1) < 0.5).mean() > 0.01  # lines and text of the plot
    differs = np.abs(shot - bare).max(axis=-1) > 0.1
    assert differs.mean() > 0.03, "the page looks the same without its images"


# --- the zoomable time-series plots (uPlot, embedded) ---------------------------------------------

CHART_PROBE = """<script>
window.addEventListener("load", function () { setTimeout(function () {
  var out = {uplot: typeof uPlot, charts: [], steps: {}};
  var charts = window.trirotorCharts || [];
  function scales() { return charts.map(function (c) { return [c.scales.x.min, c.scales.x.max]; }); }
  charts.forEach(function (c) {
    var r = c.root.getBoundingClientRect();
    out.charts.push({id: c.root.parentNode.id, w: c.width, h: c.height, n: c.data[0].length,
                     series: c.series.length, box: {x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height}});
  });
  function done() {
    var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  out.steps.initial = scales();
  if (charts.length < 2) { done(); return; }
  var c = charts[1], r = c.over.getBoundingClientRect();
  var cx = r.left + r.width / 2, cy = r.top + r.height / 2;
  var steps = [  // uPlot commits a new scale in a microtask: each step is read after a tick
    function () {
      c.over.dispatchEvent(new WheelEvent("wheel", {deltaY: -120, clientX: cx, clientY: cy, bubbles: true, cancelable: true}));
      c.over.dispatchEvent(new WheelEvent("wheel", {deltaY: -120, clientX: cx, clientY: cy, bubbles: true, cancelable: true}));
    },
    function () {
      out.steps.wheel = scales();
      c.over.dispatchEvent(new MouseEvent("mousedown", {shiftKey: true, clientX: cx, clientY: cy, bubbles: true, cancelable: true}));
      document.dispatchEvent(new MouseEvent("mousemove", {shiftKey: true, clientX: cx - 150, clientY: cy, bubbles: true}));
      document.dispatchEvent(new MouseEvent("mouseup", {clientX: cx - 150, clientY: cy, bubbles: true}));
    },
    function () {
      out.steps.pan = scales();
      c.over.dispatchEvent(new MouseEvent("dblclick", {clientX: cx, clientY: cy, bubbles: true}));
    },
    function () { out.steps.reset = scales(); }
  ];
  (function next(i) { if (i === steps.length) { done(); return; } steps[i](); setTimeout(function () { next(i + 1); }, 30); })(0);
}, 50); });
</script>"""

LONG = SCENARIO.replace("duration = 0.9", "duration = 10.0").replace('name = "browser_check"', 'name = "browser_long"')


@pytest.fixture(scope="module")
def charts(chromium: str, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A 10 s run of 3,335 samples (as paper_tracking), its report's plots probed and zoomed."""
    tmp = tmp_path_factory.mktemp("charts")
    src = tmp / "browser_long.toml"
    src.write_text(textwrap.dedent(LONG), encoding="utf-8")
    with Simulator() as sim:
        result = evaluate(sim, load_scenario(src))
        outdir = write_outputs(result, tmp / "out" / "browser_long", figures=False, fmu_path=sim.plant.fmu_path)
    page = outdir / "report.html"
    text = page.read_text(encoding="utf-8")
    probe_page = tmp / "probe.html"
    probe_page.write_text(text.replace("</body>", CHART_PROBE + "</body>"), encoding="utf-8")
    dom = _run_chromium(chromium, tmp / "profile-dom", probe_page, "--virtual-time-budget=10000",
                        "--dump-dom", f"--window-size={WIDTH},2400").stdout
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, flags=re.S)
    assert found, "the chart probe did not run"
    import html

    probe = json.loads(html.unescape(found.group(1)))
    last = max((c["box"]["y"] + c["box"]["h"] for c in probe["charts"]), default=2400)
    height = int(min(max(2400, last + 40), 9000))
    return {"result": result, "text": text, "probe": probe, "height": height,
            "shot": _screenshot(chromium, tmp, page, height, "charts")}


def test_the_report_is_one_file_with_uplot_embedded_and_its_licence(charts: dict) -> None:
    text = charts["text"]
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=\"(?!data:)", text), "an external resource"
    assert "Copyright (c) 2022 Leon Sorokin" in text and "uPlot 1.6.32" in text
    assert charts["probe"]["uplot"] == "function"


def test_the_time_series_plots_are_drawn_with_every_sample(charts: dict) -> None:
    probe, result = charts["probe"], charts["result"]
    ids = [c["id"] for c in probe["charts"]]
    assert ids == ["plot-angles", "plot-tracking_error", "plot-torques", "plot-thrusts", "plot-sliding_surface"]
    assert result.data.shape[0] == 3335
    for c in probe["charts"]:
        assert c["n"] == 3335 and c["w"] > 300 and c["h"] > 200 and c["series"] >= 4, c
        region = _region(charts["shot"], c["box"])
        ink = (region.min(axis=-1) < 0.7).mean()  # lines in colour, axes and labels in grey
        assert ink > 0.01, f"{c['id']} is blank on screen ({ink:.2%} ink)"


def test_the_plots_zoom_pan_and_reset_together(charts: dict) -> None:
    steps = charts["probe"]["steps"]
    t_end = float(charts["result"].t_end)
    full = steps["initial"][0]
    assert full[0] == pytest.approx(0.0) and full[1] == pytest.approx(t_end, rel=1e-6)
    zoomed = steps["wheel"]
    assert all(z == zoomed[0] for z in zoomed), "the plots do not share the zoom"
    span = zoomed[0][1] - zoomed[0][0]
    assert span == pytest.approx(0.75 ** 2 * t_end, rel=1e-3)
    panned = steps["pan"][0]
    assert panned[1] - panned[0] == pytest.approx(span, rel=1e-6) and panned[0] > zoomed[0][0]
    assert steps["reset"][0] == pytest.approx(full)
