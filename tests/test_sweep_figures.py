"""The sweep figures as drawn fast (issue 25): their content (files, sizes, pixels, colours), the same
files from one process and from two (the histograms in a forked child), a child that fails redone in
this process, pasted x axes equal to drawn ones, long x labels broken into lines, and the x limits of
each metric-vs-value figure taken from its own value."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_outputs import result, synthetic  # noqa: E402

from trirotor.outputs import side_process, sweep_report  # noqa: E402
from trirotor.outputs.sweep_report import write_figures  # noqa: E402

BASE = """\
kind = "trirotor.scenario"
name = "tiny"
duration = 0.3
Ts = 0.003

[controller]
type = "smc_tde"

[disturbance.h_phi]
type = "sine"
amplitude = 1.0
frequency = 1.0

[[criteria]]
metric = "max_error"
axis = "phi"
max = 0.25

[[criteria]]
metric = "settling_time"
axis = "theta"
max = 0.9
"""

MC = """\
kind = "trirotor.sweep"
name = "mc"
base = "base.toml"
runs = 40
seed = 3

[[dimension]]
path = "controller.K"
uniform = { low = 0.5, high = 4.0 }

[[dimension]]
path = "controller.lam"
uniform = { low = 5.0, high = 20.0 }

[[dimension]]
path = "disturbance.h_phi.amplitude"
uniform = { low = 0.5, high = 1.5 }
relative = true
"""

GREEN, RED = 1, 0  # the channel that dominates tab:green and tab:red (bars at alpha 0.85, points opaque)


def mc_sweep(tmp_path: Path):
    """40 runs: max_error.phi grows with K (fails above 0.25), settling_time.theta with lam."""
    def res(plan):
        k, lam = plan.drawn["controller.K"], plan.drawn["controller.lam"]
        failed = (["max_error.phi"] if 0.08 * k > 0.25 else []) + (["settling_time.theta"] if lam > 18 else [])
        r = result(0.08 * k, 0.05 * lam, failed)
        r["metrics"]["theta"]["settling_time"] = 0.05 * lam
        return r

    return synthetic(tmp_path, MC, res, BASE)


def pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def has_colour(img: np.ndarray, channel: int, at_least: int = 20) -> bool:
    """At least ``at_least`` pixels of a strong green (channel 1) or red (channel 0)."""
    img = img.astype(int)
    others = [c for c in range(3) if c != channel]
    strong = (img[..., channel] - np.maximum(img[..., others[0]], img[..., others[1]])) > 90
    return int(strong.sum()) >= at_least


def test_the_figures_of_a_monte_carlo_sweep_show_their_content(tmp_path):
    sweep, table = mc_sweep(tmp_path / "s")
    out = tmp_path / "figs"
    out.mkdir()
    names = write_figures(sweep, table, out)
    hists = [n for n in names if n.startswith("hist_")]
    scatters = [n for n in names if n.startswith("vs_")]
    assert sorted(hists) == ["hist_max_error.png", "hist_rms_error.png", "hist_settling_time.png"]
    assert scatters == ["vs_controller.K.png", "vs_controller.lam.png", "vs_disturbance.h_phi.amplitude.png"]
    assert len(names) == len(set(names)) == 6 and sorted(os.listdir(out)) == sorted(names)
    for n in names:
        img = pixels(out / n)
        assert img.shape == ((297, 1026, 3) if n.startswith("hist_") else (632, 880, 3)), n
        assert (out / n).stat().st_size > 10_000, n
        ink = np.any(img < 200, axis=2).mean()  # text, frames, bars, points: not blank
        assert 0.01 < ink < 0.5, (n, ink)
    # bars and points coloured by their panel's criterion: some passed, some failed
    for n in ("hist_max_error.png", "hist_settling_time.png", "vs_controller.K.png"):
        img = pixels(out / n)
        assert has_colour(img, GREEN) and has_colour(img, RED), n


def test_one_process_and_two_write_the_same_files(tmp_path):
    sweep, table = mc_sweep(tmp_path / "s")
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    names = write_figures(sweep, table, one, processes=1)
    assert write_figures(sweep, table, two, processes=2) == names
    for n in names:
        assert (one / n).read_bytes() == (two / n).read_bytes(), n


def test_histograms_whose_child_failed_are_drawn_here(tmp_path, monkeypatch):
    sweep, table = mc_sweep(tmp_path / "s")
    ref = tmp_path / "ref"
    ref.mkdir()
    names = write_figures(sweep, table, ref, processes=1)
    started = []
    real_start = side_process.start

    def failing(work):  # a child that dies before drawing anything
        def die():
            raise RuntimeError("no")

        pid = real_start(die)
        started.append(pid)
        return pid

    monkeypatch.setattr(sweep_report.side_process, "start", failing)
    out = tmp_path / "out"
    out.mkdir()
    assert write_figures(sweep, table, out) == names
    assert started and (started[0] is not None or side_process.usable_cpus() < 2)
    for n in names:
        assert (out / n).read_bytes() == (ref / n).read_bytes(), n


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
def test_the_side_process_reports_its_child(monkeypatch):
    if side_process.usable_cpus() >= 2:
        assert side_process.finish(side_process.start(lambda: None)) is True

        def boom():
            raise ValueError("x")

        assert side_process.finish(side_process.start(boom)) is False
        slow = side_process.start(lambda: time.sleep(30))
        assert side_process.finish(slow, timeout_s=0.2) is False  # killed and reaped
        with pytest.raises(ChildProcessError):
            os.waitpid(slow, os.WNOHANG)
    monkeypatch.setattr(side_process, "usable_cpus", lambda: 1)
    assert side_process.start(lambda: None) is None  # one CPU: the caller does the work


def test_pasted_x_axes_are_the_pixels_of_drawn_ones(tmp_path, monkeypatch):
    sweep, table = mc_sweep(tmp_path / "s")
    pasted, drawn = tmp_path / "pasted", tmp_path / "drawn"
    pasted.mkdir()
    drawn.mkdir()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    moved = []
    restore = FigureCanvasAgg.restore_region

    def counting(self, region, bbox=None, xy=None):
        moved.append(xy is not None)
        return restore(self, region, bbox, xy)

    monkeypatch.setattr(FigureCanvasAgg, "restore_region", counting)
    names = write_figures(sweep, table, pasted, processes=1)
    assert sum(moved) == 2 * 3  # each figure: the x axes of two columns pasted from the first
    monkeypatch.setattr(sweep_report, "_draw_x_axes",
                        lambda canvas, axes, background: [ax.draw_artist(ax.xaxis) for ax in axes])
    write_figures(sweep, table, drawn, processes=1)
    for n in names:
        assert (pasted / n).read_bytes() == (drawn / n).read_bytes(), n


def test_a_long_x_label_is_broken_into_lines_that_fit():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(dpi=80)
    label = ax.xaxis.label
    label.set_fontsize(8)
    short = "controller.K [rad/s^2]"
    assert sweep_report._fitted_label(short, label, 250) == short
    long = "disturbance.h_theta.amplitude (factor on the base value) [-]"
    fitted = sweep_report._fitted_label(long, label, 250)
    assert fitted == "disturbance.h_theta.amplitude\n(factor on the base value) [-]"
    label.set_text(fitted)
    assert label.get_window_extent(fig.canvas.get_renderer()).width <= 250
    words = "a_very_long_column_name with several words that do not fit on one line at all"
    assert "\n" in sweep_report._fitted_label(words, label, 150)
    plt.close(fig)


def test_each_value_figure_has_the_x_limits_of_its_own_values(tmp_path, monkeypatch):
    sweep, table = mc_sweep(tmp_path / "s")
    limits = {}
    save = sweep_report._save_canvas

    def recording(canvas, path, dpi):
        axes = [ax for ax in canvas.figure.axes if ax.get_visible()]
        limits[path.name] = [ax.get_xlim() for ax in axes]
        save(canvas, path, dpi)

    monkeypatch.setattr(sweep_report, "_save_canvas", recording)
    out = tmp_path / "out"
    out.mkdir()
    write_figures(sweep, table, out, processes=1)
    for name, (lo, hi) in {"vs_controller.K.png": (0.5, 4.0), "vs_controller.lam.png": (5.0, 20.0),
                           "vs_disturbance.h_phi.amplitude.png": (0.5, 1.5)}.items():
        for x0, x1 in limits[name]:  # every panel: the value's range and a margin, no other value's
            assert lo - 0.1 * (hi - lo) <= x0 < lo + 0.1 * (hi - lo), (name, x0)
            assert hi - 0.1 * (hi - lo) < x1 <= hi + 0.1 * (hi - lo), (name, x1)
