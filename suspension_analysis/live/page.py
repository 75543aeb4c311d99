# ruff: noqa: E501 - the page's JavaScript is kept as written, not wrapped at 110 columns
"""The live view page: one HTML document with inline CSS and JavaScript (canvas plots, no CDN).

It polls ``data.json`` every ``poll_ms`` and redraws: the latest lap's key numbers, the lap table,
speed, corner loads, ride heights and slip angles against time, and the track map with the car.
Corner colours are the report's (front left blue, front right vermilion, rear left green, rear right
amber). After each successful update it sets ``data-updates`` on ``<body>`` (the headless test reads it).
"""

from __future__ import annotations

import json

from suspension_analysis.report.style import CORNER_COLOURS

PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Trackside live view</title>
<style>
body{font-family:system-ui,sans-serif;margin:0;padding:8px 14px;background:#fafafa;color:#222}
h1{font-size:1.2em;margin:4px 0}#status{font-size:0.85em;color:#555}
.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(520px,1fr));gap:10px}
.card{background:#fff;border:1px solid #ddd;border-radius:4px;padding:6px 10px}
.card h2{font-size:0.95em;margin:2px 0 4px}canvas{width:100%;height:220px;display:block}
table{border-collapse:collapse;font-size:0.82em}th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f0f0f0}.big{font-size:1.6em;font-weight:600;margin-right:18px}
.sw{display:inline-block;width:10px;height:10px;border-radius:2px;margin:0 3px 0 8px}
#errors{color:#b00;font-size:0.85em}
</style></head>
<body data-updates="0">
<h1>Trackside live view</h1>
<div id="status">waiting for data…</div><div id="errors"></div>
<div class="card"><span class="big" id="speed">– m/s</span><span class="big" id="lapnow">lap –</span>
<span class="big" id="lastlap">last –</span><span class="big" id="bestlap">best –</span>
<span id="balance"></span><span id="legend"></span></div>
<div class="grid">
<div class="card"><h2>Latest lap: key numbers</h2><div id="keynumbers">no complete lap yet</div></div>
<div class="card"><h2>Laps</h2><div id="laps">–</div></div>
<div class="card"><h2>Speed [m/s]</h2><canvas id="c_speed"></canvas></div>
<div class="card"><h2>Track map (car = black dot)</h2><canvas id="c_track"></canvas></div>
<div class="card"><h2>Corner loads Fz [kN]</h2><canvas id="c_fz"></canvas></div>
<div class="card"><h2>Ride height change [mm]</h2><canvas id="c_rh"></canvas></div>
<div class="card"><h2>Slip angle [deg]</h2><canvas id="c_slip"></canvas></div>
<div class="card"><h2>Yaw moment [N·m]</h2><canvas id="c_yaw"></canvas></div>
</div>
<script>
"use strict";
const COLOURS = __COLOURS__;
const CORNERS = ["fl", "fr", "rl", "rr"];
const POLL_MS = __POLL_MS__;
let updates = 0;
function err(e) { document.getElementById("errors").textContent = "error: " + e; }
window.addEventListener("error", function (e) { err(e.message); });
function fmt(x, d, s) { return (x === null || x === undefined) ? "–" : (x * (s || 1)).toFixed(d); }
document.getElementById("legend").innerHTML = CORNERS.map(function (c) {
  return '<span class="sw" style="background:' + COLOURS[c] + '"></span>' + c; }).join("");

function setup(canvas) {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(200, Math.round(r.width * dpr)); canvas.height = Math.round(220 * dpr);
  const g = canvas.getContext("2d"); g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, canvas.width, canvas.height); g.font = "11px sans-serif";
  return {g: g, w: canvas.width / dpr, h: canvas.height / dpr};
}
function range(arrs) {
  let lo = Infinity, hi = -Infinity;
  arrs.forEach(function (a) { a.forEach(function (v) { if (v !== null && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
  if (!isFinite(lo)) { lo = 0; hi = 1; } if (hi - lo < 1e-9) { hi = lo + 1; }
  return [lo, hi];
}
// Lines against time: ts (one array), ys: list of {v: array, c: colour}.
function lines(id, ts, ys) {
  const cv = document.getElementById(id), s = setup(cv), g = s.g, L = 46, R = 8, T = 8, B = 22;
  if (!ts.length) { g.fillText("no data yet", L, 30); cv.dataset.points = "0"; return; }
  const xr = [ts[0], ts[ts.length - 1] + 1e-9], yr = range(ys.map(function (y) { return y.v; }));
  const X = function (t) { return L + (t - xr[0]) / (xr[1] - xr[0]) * (s.w - L - R); };
  const Y = function (v) { return s.h - B - (v - yr[0]) / (yr[1] - yr[0]) * (s.h - T - B); };
  g.strokeStyle = "#ccc"; g.strokeRect(L, T, s.w - L - R, s.h - T - B); g.fillStyle = "#444";
  [yr[0], (yr[0] + yr[1]) / 2, yr[1]].forEach(function (v) { g.fillText(v.toPrecision(3), 2, Y(v) + 4); });
  g.fillText(xr[0].toFixed(0) + " s", L, s.h - 6); g.fillText(xr[1].toFixed(0) + " s", s.w - R - 40, s.h - 6);
  let n = 0;
  ys.forEach(function (y) {
    g.strokeStyle = y.c; g.lineWidth = 1.3; g.beginPath(); let pen = false;
    for (let i = 0; i < ts.length; i++) {
      const v = y.v[i]; if (v === null || !isFinite(v)) { pen = false; continue; }
      if (pen) g.lineTo(X(ts[i]), Y(v)); else { g.moveTo(X(ts[i]), Y(v)); pen = true; } n++;
    }
    g.stroke();
  });
  cv.dataset.points = String(n);
}
function corners(series, scale) {
  return CORNERS.map(function (c, i) {
    return {v: series.v.map(function (row) { return row === null || row[i] === null ? null : row[i] * scale; }), c: COLOURS[c]};
  });
}
function track(tr) {
  const cv = document.getElementById("c_track"), s = setup(cv), g = s.g;
  if (!tr.x.length) { g.fillText("no track yet", 10, 30); cv.dataset.points = "0"; return; }
  const xr = range([tr.x]), yr = range([tr.y]);
  const k = Math.min((s.w - 20) / (xr[1] - xr[0]), (s.h - 20) / (yr[1] - yr[0]));
  const X = function (x) { return 10 + (x - xr[0]) * k; }, Y = function (y) { return s.h - 10 - (y - yr[0]) * k; };
  g.strokeStyle = "#888"; g.lineWidth = 2; g.beginPath();
  tr.x.forEach(function (x, i) { if (i) g.lineTo(X(x), Y(tr.y[i])); else g.moveTo(X(x), Y(tr.y[i])); });
  g.stroke();
  if (tr.position) { g.fillStyle = "#000"; g.beginPath(); g.arc(X(tr.position[0]), Y(tr.position[1]), 5, 0, 6.3); g.fill(); }
  cv.dataset.points = String(tr.x.length);
}
function keyTable(lap) {
  if (!lap) return "no complete lap yet";
  const rows = [["ride height min [mm]", "ride_height_min_m", 1, 1000], ["ride height max [mm]", "ride_height_max_m", 1, 1000],
    ["peak Fz [kN]", "fz_max_n", 2, 0.001], ["peak |slip angle| [deg]", "slip_angle_peak_rad", 2, 57.29578],
    ["peak |slip ratio| [%]", "slip_ratio_peak", 1, 100], ["saturated [s]", "saturated_s", 2, 1]];
  let h = "<table><tr><th>lap " + lap.lap + (lap.time_s ? " (" + lap.time_s.toFixed(3) + " s)" : " (running)") + "</th>" +
    CORNERS.map(function (c) { return '<th><span class="sw" style="background:' + COLOURS[c] + '"></span>' + c + "</th>"; }).join("") + "</tr>";
  rows.forEach(function (r) { h += "<tr><td>" + r[0] + "</td>" + lap[r[1]].map(function (v) { return "<td>" + fmt(v, r[2], r[3]) + "</td>"; }).join("") + "</tr>"; });
  h += "<tr><td>max speed [m/s]</td><td colspan=4>" + fmt(lap.speed_max_mps, 1) + "</td></tr>";
  h += "<tr><td>understeer / oversteer [s]</td><td colspan=4>" + fmt(lap.understeer_s, 1) + " / " + fmt(lap.oversteer_s, 1) + "</td></tr>";
  return h + "</table>";
}
function update(d) {
  const sp = d.series;
  lines("c_speed", sp.speed_mps.t, [{v: sp.speed_mps.v, c: "#333"}]);
  lines("c_fz", sp.fz_n.t, corners(sp.fz_n, 0.001));
  lines("c_rh", sp.ride_height_m.t, corners(sp.ride_height_m, 1000));
  lines("c_slip", sp.slip_angle_rad.t, corners(sp.slip_angle_rad, 57.29578));
  lines("c_yaw", sp.yaw_moment_nm.t, [{v: sp.yaw_moment_nm.v, c: "#333"}]);
  track(d.track);
  const laps = d.laps, last = laps.length ? laps[laps.length - 1] : null;
  let best = null; laps.forEach(function (l) { if (!best || l.time_s < best.time_s) best = l; });
  document.getElementById("speed").textContent = fmt(d.latest.speed_mps, 1) + " m/s";
  document.getElementById("lapnow").textContent = "lap " + (d.current_lap ? d.current_lap.lap : "–");
  document.getElementById("lastlap").textContent = "last " + (last ? last.time_s.toFixed(3) + " s" : "–");
  document.getElementById("bestlap").textContent = "best " + (best ? best.time_s.toFixed(3) + " s" : "–");
  const bal = ["neutral", "understeer", "oversteer"][d.latest.balance || 0];
  document.getElementById("balance").textContent = "balance: " + bal;
  document.getElementById("keynumbers").innerHTML = keyTable(last || d.current_lap);
  document.getElementById("laps").innerHTML = laps.length ? "<table><tr><th>lap</th><th>time [s]</th><th>max speed [m/s]</th></tr>" +
    laps.map(function (l) { return "<tr><td>" + l.lap + "</td><td>" + l.time_s.toFixed(3) + "</td><td>" + fmt(l.speed_max_mps, 1) + "</td></tr>"; }).join("") +
    "</table>" : "no complete lap yet";
  const rates = Object.keys(d.rates_hz).map(function (k) { return k + " " + d.rates_hz[k].toFixed(0) + " Hz"; }).join(", ");
  updates += 1; document.body.dataset.updates = String(updates);
  document.getElementById("status").textContent = "updated " + new Date(d.updated_unix_s * 1000).toLocaleTimeString() + " — " + rates;
}
function poll() {
  fetch("data.json", {cache: "no-store"}).then(function (r) { return r.json(); }).then(update)
    .catch(function (e) { err(e); }).finally(function () { setTimeout(poll, POLL_MS); });
}
poll();
</script></body></html>
"""


def page_html(poll_ms: int = 500) -> str:
    """The page, with the corner colours and the poll period filled in."""
    return PAGE.replace("__COLOURS__", json.dumps(CORNER_COLOURS)).replace("__POLL_MS__", str(int(poll_ms)))
