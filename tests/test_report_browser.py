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
