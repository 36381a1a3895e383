"""Zoomable time-series plots for report.html, drawn in the browser by uPlot.

uPlot (https://github.com/leeoniya/uPlot, MIT licence, ``uPlot.LICENSE`` beside this file) is a small
(50 kB), dependency-free canvas plotting library. Its minified build is embedded in the page with the
run's data, so report.html stays one self-contained file that works offline. Drag across a plot to
zoom in on that time span, turn the mouse wheel to zoom around the pointer, drag with Shift held to
pan, double-click to see the whole run again; the plots of one report share their time axis and
cursor. The PNG figures stay in the page for printing and for readers without JavaScript.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.analysis.evaluate import RunResult
from trirotor.spec.scenario import AXES

_HERE = Path(__file__).resolve().parent
UPLOT_VERSION = "1.6.32"
_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")

#: The controls, said once above the plots.
HOW_TO = ("Drag across a plot to zoom in on that time span; mouse wheel: zoom around the pointer; "
          "Shift + drag: pan; double-click: the whole run. The plots share the time axis.")


def uplot_assets() -> tuple[str, str, str]:
    """(minified JavaScript, CSS, licence text) of the embedded uPlot."""
    return ((_HERE / "uPlot.iife.min.js").read_text(encoding="utf-8"),
            (_HERE / "uPlot.min.css").read_text(encoding="utf-8"),
            (_HERE / "uPlot.LICENSE").read_text(encoding="utf-8"))


def _series(result: RunResult, names: list[str]) -> list[str]:
    return [n for n in names if n in result.columns and np.any(np.isfinite(result.column(n)))]


def _bounds(result: RunResult, metric: str, axis_names: dict[str, str]) -> list[dict[str, Any]]:
    """Horizontal lines for a metric's bounds: +-bound on |y| metrics, one line per value with the
    axes it bounds (``max_error <= 0.0005 (phi, theta)``)."""
    axes_of: dict[tuple[float, str], list[str]] = {}
    for v in result.verdicts:
        if v.metric != metric or v.axis not in axis_names:
            continue
        for b in (v.max, v.min):
            if b is not None:
                axes_of.setdefault((b, "<=" if b is v.max else ">="), []).append(v.axis)
    out = []
    for (b, op), axes in axes_of.items():
        for y in (b, -b):
            out.append({"y": y, "label": f"{metric} {op} {b:g} ({', '.join(axes)})" if y >= 0 else ""})
    return out


def plot_specs(result: RunResult) -> list[dict[str, Any]]:
    """The interactive plots of a run: id, title, y label, columns (or derived errors), bounds."""
    sc = result.scenario
    specs = [{"id": "angles", "title": "Euler angles and their references", "ylabel": "angle [rad]",
              "columns": _series(result, [n for a in AXES for n in (a, f"{a}_ref")]), "lines": []},
             {"id": "tracking_error", "title": "Tracking error e = angle - reference", "ylabel": "e [rad]",
              "columns": [f"e_{a}" for a in AXES],
              "lines": _bounds(result, "max_error", {a: a for a in AXES})},
             {"id": "torques", "title": "Applied body torques", "ylabel": "torque [N m]",
              "columns": _series(result, [f"tau_{a}" for a in AXES]),
              "lines": _bounds(result, "peak_torque", {a: a for a in AXES})}]
    if sc.actuation.mode == "thrust":
        lines = [{"y": b, "label": f"{n} = {b:g} N"} for n, b in (("f_min", sc.actuation.f_min),
                                                               ("f_max", sc.actuation.f_max)) if b is not None]
        specs.append({"id": "thrusts", "title": "Rotor thrusts", "ylabel": "thrust [N]",
                      "columns": _series(result, ["f1", "f2", "f3"]), "lines": lines + [{"y": 0.0, "label": "0 N"}]})
    sliding = _series(result, [f"S_{a}" for a in AXES])
    if sliding:
        specs.append({"id": "sliding_surface", "title": "Sliding variables S", "ylabel": "S [rad/s]",
                      "columns": sliding, "lines": []})
    return [s for s in specs if s["columns"]]


def _numbers(values: np.ndarray) -> list[float | None]:
    """Seven significant digits (what a plot resolves), None where there is no number."""
    return [float(f"{v:.7g}") if math.isfinite(v) else None for v in values.tolist()]


def plot_data(result: RunResult) -> dict[str, Any]:
    """The JSON the page's script draws: the time column once, then each plot's series."""
    t = result.column("time")
    cols: dict[str, list[float | None]] = {}
    specs = plot_specs(result)
    for spec in specs:
        for name in spec["columns"]:
            if name in cols:
                continue
            if name.startswith("e_"):
                a = name[2:]
                cols[name] = _numbers(result.column(a) - result.column(f"{a}_ref"))
            else:
                cols[name] = _numbers(result.column(name))
    return {"time": _numbers(t), "columns": cols, "plots": specs, "colors": list(_COLORS)}


_SCRIPT = r"""
(function () {
  var D = JSON.parse(document.getElementById("trirotor-data").textContent);
  var charts = [];
  window.trirotorCharts = charts;
  var sync = uPlot.sync("trirotor");
  // The time span shown, kept here as well: uPlot commits a new scale in a microtask, and several
  // wheel events may come before it does.
  var view = {min: D.time[0], max: D.time[D.time.length - 1]};
  function show(min, max) {
    view = {min: min, max: max};
    charts.forEach(function (c) { c.setScale("x", {min: min, max: max}); });
  }
  function width(el) { return Math.max(320, Math.min(1100, el.clientWidth - 10)); }
  function wheelZoom(u) {
    u.over.addEventListener("wheel", function (e) {
      e.preventDefault();
      var span = view.max - view.min, f = e.deltaY < 0 ? 0.75 : 1 / 0.75;
      var rect = u.over.getBoundingClientRect();
      var at = view.min + span * Math.max(0, Math.min(1, (e.clientX - rect.left) / rect.width));
      var lo = D.time[0], hi = D.time[D.time.length - 1];
      var nspan = Math.min(hi - lo, span * f), min = at - (at - view.min) * nspan / span;
      min = Math.max(lo, Math.min(min, hi - nspan));
      show(min, min + nspan);
    }, {passive: false});
  }
  function shiftPan(u) {
    u.over.addEventListener("mousedown", function (e) {
      if (!e.shiftKey) return;
      e.preventDefault(); e.stopPropagation();
      var x0 = e.clientX, s = {min: view.min, max: view.max};
      var perPx = (s.max - s.min) / u.over.clientWidth;
      function move(ev) {
        var d = (ev.clientX - x0) * perPx;
        show(s.min - d, s.max - d);
      }
      function up() { document.removeEventListener("mousemove", move); document.removeEventListener("mouseup", up); }
      document.addEventListener("mousemove", move); document.addEventListener("mouseup", up);
    }, true);
  }
  function boundLines(lines) {
    return {hooks: {draw: [function (u) {
      var ctx = u.ctx; ctx.save(); ctx.strokeStyle = "#d62728"; ctx.lineWidth = 1;
      ctx.setLineDash([6, 4]); ctx.font = "11px sans-serif"; ctx.fillStyle = "#d62728";
      lines.forEach(function (l) {
        var y = Math.round(u.valToPos(l.y, "y", true));
        if (y < u.bbox.top || y > u.bbox.top + u.bbox.height) return;
        ctx.beginPath(); ctx.moveTo(u.bbox.left, y); ctx.lineTo(u.bbox.left + u.bbox.width, y); ctx.stroke();
        if (l.label) ctx.fillText(l.label, u.bbox.left + 4, y - 3);
      });
      ctx.restore();
    }]}};
  }
  D.plots.forEach(function (p) {
    var el = document.getElementById("plot-" + p.id);
    var series = [{label: "t [s]"}], data = [D.time];
    p.columns.forEach(function (name, i) {
      series.push({label: name, stroke: D.colors[i % D.colors.length], width: 1,
                   dash: /_ref$/.test(name) ? [5, 3] : undefined, spanGaps: false});
      data.push(D.columns[name]);
    });
    var lo = Math.min.apply(null, p.lines.map(function (l) { return l.y; }).concat([Infinity]));
    var hi = Math.max.apply(null, p.lines.map(function (l) { return l.y; }).concat([-Infinity]));
    var opts = {title: p.title, width: width(el), height: 260, series: series,
                cursor: {sync: {key: sync.key, setSeries: false}, drag: {x: true, y: false, setScale: true}},
                scales: {x: {time: false}, y: {range: function (u, dmin, dmax) {
                  var a = Math.min(dmin, isFinite(lo) && p.id !== "tracking_error" ? lo : dmin);
                  var b = Math.max(dmax, isFinite(hi) && p.id !== "tracking_error" ? hi : dmax);
                  if (a === b) { a -= 1; b += 1; }
                  var pad = 0.05 * (b - a); return [a - pad, b + pad]; }}},
                axes: [{label: "time t [s]"}, {label: p.ylabel, size: 70}],
                hooks: {setScale: [function (u, key) {  // a drag-select zoom: keep the view in step
                  if (key === "x") view = {min: u.scales.x.min, max: u.scales.x.max}; }]},
                plugins: p.lines.length ? [boundLines(p.lines)] : []};
    var u = new uPlot(opts, data, el);
    u.over.addEventListener("dblclick", function () { show(D.time[0], D.time[D.time.length - 1]); });
    wheelZoom(u); shiftPan(u);
    charts.push(u);
  });
  window.addEventListener("resize", function () {
    charts.forEach(function (c) { c.setSize({width: width(c.root.parentNode), height: 260}); });
  });
})();
"""


def plots_html(result: RunResult) -> str:
    """The section of report.html with the interactive plots: the plot boxes, the data, uPlot
    itself (its licence in a comment beside it) and the script that draws them; '' when the run
    has fewer than two samples."""
    if result.data.shape[0] < 2:
        return ""
    js, css, licence = uplot_assets()
    data = json.dumps(plot_data(result), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    boxes = "".join(f'<div class="tsplot" id="plot-{s["id"]}"></div>' for s in plot_specs(result))
    return "\n".join([
        "<h2>Interactive time series</h2>",
        f'<p class="howto">{HOW_TO}</p>',
        f"<style>{css}.tsplot{{margin:.5em 0 1.2em}}.howto{{font-size:90%;color:#555}}</style>",
        f'<div id="tsplots">{boxes}</div>',
        f'<script type="application/json" id="trirotor-data">{data}</script>',
        f"<script>/* uPlot {UPLOT_VERSION}, https://github.com/leeoniya/uPlot\n{licence}*/\n{js}</script>",
        f"<script>{_SCRIPT}</script>",
    ])
