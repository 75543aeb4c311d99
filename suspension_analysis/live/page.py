# ruff: noqa: E501 - the page's JavaScript is kept as written, not wrapped at 120 columns
"""The live view page: one HTML document with inline CSS and JavaScript (SVG plots, nothing loaded from
elsewhere).

It polls ``data.json`` every ``poll_ms`` and redraws: the headline (speed in km/h, the current lap and
its live delta to the best lap, last and best lap times as m:ss.sss, the understeer), a banner with the
latest diagnostics of every node that is not OK, the lap tables (the current run's laps, and below them
the frozen laps of earlier runs of a looped replay), the latest lap's key numbers, the track map, and
the current lap's speed (the best lap's beside it), delta to the best lap, corner loads, ride heights,
slip angles, understeer and yaw moment against lap distance. Axes carry a grid and plain-number tick
labels on 1-2-5 steps (no exponent, no negative zero), units in the titles. When no data arrives (the
replay ended, the server stopped) the last state stays drawn and the status line says for how long.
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
h1{font-size:1.2em;margin:4px 0}#status{font-size:0.85em;color:#555}#status.stale{color:#a15c00;font-weight:600}
#banner{margin:6px 0;padding:6px 10px;border-radius:4px;font-size:0.92em}#banner:empty{display:none}
#banner.warn{background:#fff4d6;border:1px solid #e0a800;color:#6b4e00}
#banner.error{background:#fde2e1;border:1px solid #c62828;color:#8b0000}
.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(520px,1fr));gap:10px}
.card{background:#fff;border:1px solid #ddd;border-radius:4px;padding:6px 10px}
.card h2{font-size:0.95em;margin:2px 0 4px}.plot svg{width:100%;height:auto;display:block}
svg text{font:11px sans-serif;fill:#444}svg .axis-title{fill:#222}
table{border-collapse:collapse;font-size:0.82em;margin-bottom:6px}th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f0f0f0}caption{text-align:left;font-weight:600;padding:2px 0}table.frozen{color:#555}
tr.best td{font-weight:700}.big{font-size:1.6em;font-weight:600;margin-right:18px}.small{color:#666;margin-right:18px}
.ahead{color:#1b7f3b}.behind{color:#c62828}
.sw{display:inline-block;width:10px;height:10px;border-radius:2px;margin:0 3px 0 8px}
#errors{color:#b00;font-size:0.85em}
</style></head>
<body data-updates="0">
<h1>Trackside live view</h1>
<div id="status">waiting for data…</div><div id="errors"></div><div id="banner"></div>
<div class="card"><span class="big" id="speed">– km/h</span><span class="small" id="speed_ms">– m/s</span>
<span class="big" id="lapnow">lap –</span><span class="big" id="delta">Δ –</span>
<span class="big" id="lastlap">last –</span><span class="big" id="bestlap">best –</span>
<div><span class="small" id="understeer"></span><span class="small" id="balance"></span><span class="small" id="legend">corners:</span></div></div>
<div class="grid">
<div class="card"><h2>Laps (lap time m:ss.sss, Δ to the best lap)</h2><div id="laps">no complete lap yet</div></div>
<div class="card"><h2>Latest lap: key numbers</h2><div id="keynumbers">no complete lap yet</div></div>
<div class="card"><h2>Speed [km/h] (current lap; best lap grey)</h2><div class="plot" id="p_speed"></div></div>
<div class="card"><h2>Delta to the best lap [s] (positive = behind)</h2><div class="plot" id="p_delta"></div></div>
<div class="card"><h2>Track map (car = black dot, start/finish = red)</h2><div class="plot" id="p_track"></div></div>
<div class="card"><h2>Corner loads Fz [kN]</h2><div class="plot" id="p_fz"></div></div>
<div class="card"><h2>Ride height change [mm]</h2><div class="plot" id="p_rh"></div></div>
<div class="card"><h2>Slip angle [deg]</h2><div class="plot" id="p_slip"></div></div>
<div class="card"><h2>Understeer, front minus rear slip angle [deg] (positive = understeer)</h2><div class="plot" id="p_us"></div></div>
<div class="card"><h2>Yaw moment, transient [kN·m]</h2><div class="plot" id="p_yaw"></div></div>
</div>
<script>
"use strict";
const COLOURS = __COLOURS__;
const CORNERS = ["fl", "fr", "rl", "rr"];
const POLL_MS = __POLL_MS__;
const STALE_S = 2.0;
const DEG = 57.29577951308232, KMH = 3.6;
const W = 560, H = 220, ML = 54, MR = 12, MT = 10, MB = 36;
const LEVELS = {1: "warning", 2: "error", 3: "stale"};
let updates = 0, last = null, lastOk = null;
function err(e) { document.getElementById("errors").textContent = "error: " + e; }
window.addEventListener("error", function (e) { err(e.message); });
function esc(s) { return String(s).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;"); }
function ok(x) { return x !== null && x !== undefined && isFinite(x); }
// Plain decimal text of x with d decimals: the minus sign U+2212, and never a negative zero.
function num(x, d) {
  if (!ok(x)) return "–";
  let s = x.toFixed(d);
  if (/^-0\.?0*$/.test(s)) s = s.slice(1);
  return s.replace("-", "\u2212");
}
function fmt(x, d, k) { return ok(x) ? num(x * (k || 1), d) : "–"; }
function signed(x, d) { const s = num(x, d); return (ok(x) && s !== num(0, d) && x > 0) ? "+" + s : s; }
// Lap time m:ss.sss (rounded to the millisecond first, so 59.9996 s is 1:00.000).
function mss(t) {
  if (!ok(t)) return "–";
  const ms = Math.round(t * 1000), m = Math.floor(ms / 60000), s = (ms - m * 60000) / 1000;
  return m + ":" + s.toFixed(3).padStart(6, "0");
}
document.getElementById("legend").innerHTML += CORNERS.map(function (c) {
  return '<span class="sw" style="background:' + COLOURS[c] + '"></span>' + c; }).join("");

// Axis ticks: a 1-2-5 step giving about n intervals over [lo, hi]; the axis ends on ticks.
function step125(span, n) {
  const raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw))), m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}
function axis(lo, hi, n) {
  if (!ok(lo)) { lo = 0; hi = 1; }
  if (hi - lo < 1e-9 * Math.max(1, Math.abs(lo))) { const h = Math.max(Math.abs(lo) * 0.05, 0.5); lo -= h; hi += h; }
  const st = step125(hi - lo, n), k0 = Math.floor(lo / st + 1e-9), k1 = Math.ceil(hi / st - 1e-9), dec = Math.max(0, -Math.floor(Math.log10(st) + 1e-9));
  const ticks = []; for (let k = k0; k <= k1; k++) ticks.push(k * st);
  return {lo: k0 * st, hi: k1 * st, ticks: ticks, label: function (v) { return num(Math.abs(v) < st * 1e-6 ? 0 : v, dec); }};
}
function extent(arrs) {
  let lo = Infinity, hi = -Infinity;
  arrs.forEach(function (a) { a.forEach(function (v) { if (ok(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } }); });
  return isFinite(lo) ? [lo, hi] : [NaN, NaN];
}
// Lines against lap distance: traces [{x: [...], v: [...], c: colour, dash: bool}] into the element id.
function plot(id, traces, xlabel, zero) {
  const el = document.getElementById(id);
  const xe = extent(traces.map(function (t) { return t.x; })), ye = extent(traces.map(function (t) { return t.v; }));
  if (zero && ok(ye[0])) { ye[0] = Math.min(ye[0], 0); ye[1] = Math.max(ye[1], 0); }
  const xa = axis(ok(xe[0]) ? xe[0] : 0, ok(xe[1]) ? xe[1] : 100, 6), ya = axis(ye[0], ye[1], 4);
  const X = function (x) { return ML + (x - xa.lo) / (xa.hi - xa.lo) * (W - ML - MR); };
  const Y = function (v) { return H - MB - (v - ya.lo) / (ya.hi - ya.lo) * (H - MT - MB); };
  let s = '<svg viewBox="0 0 ' + W + " " + H + '">';
  xa.ticks.forEach(function (v) {
    s += '<line x1="' + X(v).toFixed(1) + '" x2="' + X(v).toFixed(1) + '" y1="' + MT + '" y2="' + (H - MB) + '" stroke="#e6e6e6"/>';
    s += '<text class="tick" x="' + X(v).toFixed(1) + '" y="' + (H - MB + 14) + '" text-anchor="middle">' + xa.label(v) + "</text>";
  });
  ya.ticks.forEach(function (v) {
    s += '<line x1="' + ML + '" x2="' + (W - MR) + '" y1="' + Y(v).toFixed(1) + '" y2="' + Y(v).toFixed(1) + '" stroke="' + (v === 0 && zero ? "#999" : "#e6e6e6") + '"/>';
    s += '<text class="tick" x="' + (ML - 5) + '" y="' + (Y(v) + 4).toFixed(1) + '" text-anchor="end">' + ya.label(v) + "</text>";
  });
  s += '<rect x="' + ML + '" y="' + MT + '" width="' + (W - ML - MR) + '" height="' + (H - MT - MB) + '" fill="none" stroke="#bbb"/>';
  s += '<text class="axis-title" x="' + ((ML + W - MR) / 2) + '" y="' + (H - 4) + '" text-anchor="middle">' + xlabel + "</text>";
  let n = 0;
  traces.forEach(function (t) {
    let d = "", pen = false;
    for (let i = 0; i < t.x.length; i++) {
      const v = t.v[i], x = t.x[i];
      if (!ok(v) || !ok(x)) { pen = false; continue; }
      d += (pen ? "L" : "M") + X(x).toFixed(1) + " " + Y(v).toFixed(1); pen = true; n++;
    }
    if (d) s += '<path d="' + d + '" fill="none" stroke="' + t.c + '" stroke-width="' + (t.dash ? 1.2 : 1.4) + '"' + (t.dash ? ' stroke-dasharray="5 3"' : "") + "/>";
  });
  if (!n) s += '<text x="' + (ML + 10) + '" y="' + (MT + 20) + '">no data yet</text>';
  el.innerHTML = s + "</svg>";
  el.dataset.points = String(n);
}
function scaled(series, k) { return {x: series.d, v: series.v.map(function (v) { return ok(v) ? v * k : null; })}; }
function corners(series, k) {
  return CORNERS.map(function (c, i) {
    return {x: series.d, v: series.v.map(function (row) { return row === null || !ok(row[i]) ? null : row[i] * k; }), c: COLOURS[c]};
  });
}
function track(tr) {
  const el = document.getElementById("p_track"), prev = tr.previous || {x: [], y: []};
  const xs = tr.x.length ? tr.x : prev.x, ys = tr.x.length ? tr.y : prev.y;
  if (!xs.length && !prev.x.length) { el.innerHTML = '<svg viewBox="0 0 ' + W + " " + H + '"><text x="10" y="30">no track yet</text></svg>'; el.dataset.points = "0"; return; }
  const xe = extent([xs, prev.x]), ye = extent([ys, prev.y]);
  const k = Math.min((W - 20) / Math.max(xe[1] - xe[0], 1), (H - 20) / Math.max(ye[1] - ye[0], 1));
  const X = function (x) { return 10 + (x - xe[0]) * k; }, Y = function (y) { return H - 10 - (y - ye[0]) * k; };
  const line = function (px, py, colour, width) {
    if (!px.length) return "";
    return '<polyline fill="none" stroke="' + colour + '" stroke-width="' + width + '" points="' + px.map(function (x, i) { return X(x).toFixed(1) + "," + Y(py[i]).toFixed(1); }).join(" ") + '"/>';
  };
  let s = '<svg viewBox="0 0 ' + W + " " + H + '">' + line(prev.x, prev.y, "#ddd", 4) + line(tr.x, tr.y, "#888", 2);
  if (tr.gate) s += '<circle cx="' + X(tr.gate[0]).toFixed(1) + '" cy="' + Y(tr.gate[1]).toFixed(1) + '" r="4" fill="#c62828"/>';
  if (tr.position) s += '<circle cx="' + X(tr.position[0]).toFixed(1) + '" cy="' + Y(tr.position[1]).toFixed(1) + '" r="5" fill="#000"/>';
  el.innerHTML = s + "</svg>";
  el.dataset.points = String(tr.x.length + prev.x.length);
}
function keyTable(lap) {
  if (!lap) return "no complete lap yet";
  const rows = [["ride height min [mm]", "ride_height_min_m", 1, 1000], ["ride height max [mm]", "ride_height_max_m", 1, 1000],
    ["peak Fz [kN]", "fz_max_n", 2, 0.001], ["peak |slip angle| [deg]", "slip_angle_peak_rad", 2, DEG],
    ["peak |slip ratio| [%]", "slip_ratio_peak", 1, 100], ["saturated [s]", "saturated_s", 2, 1]];
  let h = "<table><tr><th>" + (last && last.runs.length > 1 ? "run " + lap.run + " · " : "") + "lap " + lap.lap + (ok(lap.time_s) ? " (" + mss(lap.time_s) + ")" : " (running)") + "</th>" +
    CORNERS.map(function (c) { return '<th><span class="sw" style="background:' + COLOURS[c] + '"></span>' + c + "</th>"; }).join("") + "</tr>";
  rows.forEach(function (r) { h += "<tr><td>" + r[0] + "</td>" + lap[r[1]].map(function (v) { return "<td>" + fmt(v, r[2], r[3]) + "</td>"; }).join("") + "</tr>"; });
  h += "<tr><td>max speed [km/h]</td><td colspan=4>" + fmt(lap.speed_max_mps, 1, KMH) + "</td></tr>";
  h += "<tr><td>understeer / oversteer flag [s]</td><td colspan=4>" + fmt(lap.understeer_s, 1) + " / " + fmt(lap.oversteer_s, 1) + "</td></tr>";
  return h + "</table>";
}
// One table per run: the current run first, the frozen laps of earlier runs (a looped replay) below.
function lapTables(d) {
  const best = d.best_lap, n = d.runs.length;
  const runs = d.runs.filter(function (r) { return r.run === d.current_run; }).concat(
    d.runs.slice().reverse().filter(function (r) { return r.run !== d.current_run && r.laps.length; }));
  const tables = runs.map(function (r) {
    const current = r.run === d.current_run;
    let h = '<table class="laps' + (current ? "" : " frozen") + '" data-run="' + r.run + '"><caption>' + (n > 1 ? "run " + r.run + (current ? " (current)" : " (frozen)") : "laps") + "</caption>" +
      "<tr><th>lap</th><th>time</th><th>Δ best [s]</th><th>max speed [km/h]</th><th>length [m]</th></tr>";
    if (!r.laps.length) return h + '<tr><td colspan=5>no complete lap yet</td></tr></table>';
    r.laps.forEach(function (l) {
      const isBest = best && best.run === r.run && best.lap === l.lap;
      h += '<tr class="lap' + (isBest ? " best" : "") + '"><td>' + l.lap + '</td><td class="laptime">' + mss(l.time_s) + "</td><td>" + (best ? signed(l.time_s - best.time_s, 3) : "–") +
        "</td><td>" + fmt(l.speed_max_mps, 1, KMH) + "</td><td>" + fmt(l.length_m, 0) + "</td></tr>";
    });
    return h + "</table>";
  });
  return tables.join("");
}
function banner(list) {
  const el = document.getElementById("banner");
  el.className = list.some(function (s) { return s.level >= 2; }) ? "error" : (list.length ? "warn" : "");
  el.innerHTML = list.map(function (s) {
    return '<div class="diag" data-level="' + s.level + '"><b>' + esc(s.name) + "</b> " + (LEVELS[s.level] || "level " + s.level) + ": " + esc(s.message) + "</div>";
  }).join("");
}
function status() {
  const el = document.getElementById("status"), d = last;
  if (!d) return;
  const age = d.data_age_s, since = (Date.now() - lastOk) / 1000;
  const rates = Object.keys(d.rates_hz).map(function (k) { return k + " " + num(d.rates_hz[k], 0) + " Hz"; }).join(", ");
  if (since * 1000 > 3 * POLL_MS + 1000) {
    el.className = "stale";
    el.textContent = "no data for " + num((age || 0) + since, 0) + " s (live view not reachable) — last state kept";
  } else if (age === null || age > STALE_S) {
    el.className = "stale";
    el.textContent = age === null ? "waiting for data…" : "no data for " + num(age, 0) + " s — last state kept";
  } else {
    el.className = "";
    el.textContent = "live — updated " + new Date(d.updated_unix_s * 1000).toLocaleTimeString() + " — " + rates;
  }
}
function update(d) {
  last = d; lastOk = Date.now();
  const sp = d.series, best = d.best_lap, cur = d.current_lap, lat = d.latest;
  const speed = [Object.assign(scaled(sp.speed_mps, KMH), {c: "#222"})];
  if (best && best.speed_mps.d.length) speed.unshift(Object.assign(scaled(best.speed_mps, KMH), {c: "#9e9e9e", dash: true}));
  plot("p_speed", speed, "lap distance [m]");
  plot("p_delta", [Object.assign(scaled(sp.delta_s, 1), {c: "#6a1b9a"})], "lap distance [m]", true);
  plot("p_fz", corners(sp.fz_n, 0.001), "lap distance [m]");
  plot("p_rh", corners(sp.ride_height_m, 1000), "lap distance [m]", true);
  plot("p_slip", corners(sp.slip_angle_rad, DEG), "lap distance [m]", true);
  plot("p_us", [Object.assign(scaled(sp.understeer_rad, DEG), {c: "#00695c"})], "lap distance [m]", true);
  plot("p_yaw", [Object.assign(scaled(sp.yaw_moment_nm, 0.001), {c: "#333"})], "lap distance [m]", true);
  track(d.track);
  // The latest complete lap: of the current run, else of the latest earlier run that has one.
  const done = d.laps.length ? d.laps : [].concat.apply([], d.runs.map(function (r) { return r.laps; }));
  const lastLap = done.length ? done[done.length - 1] : null;
  document.getElementById("speed").textContent = fmt(lat.speed_mps, 0, KMH) + " km/h";
  document.getElementById("speed_ms").textContent = fmt(lat.speed_mps, 1) + " m/s";
  document.getElementById("lapnow").textContent = cur ? "lap " + cur.lap + " " + mss(cur.elapsed_s).slice(0, -2) : "lap –";
  const de = document.getElementById("delta");
  de.textContent = "Δ " + (cur && ok(cur.delta_s) ? signed(cur.delta_s, 2) + " s" : "–");
  de.className = "big" + (cur && ok(cur.delta_s) ? (cur.delta_s > 0 ? " behind" : " ahead") : "");
  document.getElementById("lastlap").textContent = "last " + (lastLap ? mss(lastLap.time_s) : "–");
  document.getElementById("bestlap").textContent = "best " + (best ? mss(best.time_s) : "–");
  document.getElementById("balance").textContent = "balance flag: " + ["neutral", "understeer", "oversteer"][lat.balance || 0];
  document.getElementById("understeer").textContent = "understeer " + fmt(lat.understeer_rad, 2, DEG) + " deg";
  document.getElementById("keynumbers").innerHTML = keyTable(lastLap || cur);
  document.getElementById("laps").innerHTML = lapTables(d);
  banner(d.banner);
  status();
  updates += 1; document.body.dataset.updates = String(updates);
}
function poll() {
  // A failed request keeps the last state drawn (status() says for how long); an error drawing it is shown.
  fetch("data.json", {cache: "no-store"}).then(function (r) { return r.json(); }).then(update, function () { status(); })
    .catch(function (e) { err(e); }).finally(function () { setTimeout(poll, POLL_MS); });
}
poll();
</script></body></html>
"""


def page_html(poll_ms: int = 500) -> str:
    """The page, with the corner colours and the poll period filled in."""
    return PAGE.replace("__COLOURS__", json.dumps(CORNER_COLOURS)).replace("__POLL_MS__", str(int(poll_ms)))
