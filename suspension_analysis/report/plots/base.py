"""Interactive figures as plotly.js specifications built from numpy, and the page code that draws them.

A figure is plain data (:class:`Plot`: plotly.js traces and layout). The report embeds plotly.js
itself (read from the installed ``plotly`` package's ``package_data/plotly.min.js``; the Python side
of plotly is never imported: it would add seconds of import and validation for what is a JSON
document) and each figure's JSON in a ``<script type="application/json">`` block, so the page needs
no network. Figures are drawn on demand (:data:`PAGE_JS`): when they come near the viewport, all of
them before printing or with ``#all`` in the address.

Zoom, pan and hover values are plotly's own. Figures with the same :attr:`Plot.link` (the distance
plots: ``"distance"``) share a cursor — hovering one shows the values at that x in the others — and
their x zoom.
"""

from __future__ import annotations

import base64
import gzip
import importlib.util
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from suspension_analysis._jit import available as jit_available
from suspension_analysis.report.errors import ReportError

if TYPE_CHECKING:
    from suspension_analysis.report.analysis import SessionAnalysis

F64 = npt.NDArray[np.float64]

G = 9.80665
"""Standard gravity, m/s², for accelerations shown in g."""
KMH_PER_MPS = 3.6

MAX_LINE_POINTS = 2_000
"""Lines are reduced to about this many points (:func:`envelope`): a figure ~1000 px wide cannot show
more, and the page stays light (an hour's session would otherwise embed 720 k points per channel)."""
MAX_SCATTER = 8_000
"""Scatter plots draw at most this many points (evenly strided)."""
DIGITS = 5
"""Significant digits kept of every embedded number (beyond what a screen or a hover label shows)."""


class Unavailable(Exception):
    """A figure cannot be drawn from this bag; the message says why (shown in its place)."""


@dataclass(frozen=True)
class Plot:
    """One interactive figure.

    Attributes:
        data: plotly.js traces (dicts; numpy arrays allowed anywhere, written rounded to :data:`DIGITS`).
        layout: plotly.js layout (merged over :data:`BASE_LAYOUT`).
        link: figures with the same non-empty link share the hover cursor and x zoom.
        height_px: height on the page, px.
    """

    data: list[dict[str, Any]]
    layout: dict[str, Any] = field(default_factory=dict)
    link: str = ""
    height_px: int = 380


@dataclass(frozen=True)
class PlotSpec:
    """One section of figures: anchor id, title, caption and the function building its plots (raises
    :class:`Unavailable` with the reason when the bag cannot give them)."""

    key: str
    title: str
    caption: str
    build: Callable[[SessionAnalysis], Sequence[Plot]]


BASE_LAYOUT: dict[str, Any] = {
    "margin": {"l": 64, "r": 16, "t": 36, "b": 48},
    "font": {"family": "system-ui, sans-serif", "size": 12},
    "hovermode": "x",
    "legend": {"orientation": "h", "y": -0.18, "font": {"size": 11}},
    "paper_bgcolor": "#fff",
    "plot_bgcolor": "#fff",
}
"""Layout every figure starts from."""

AXIS: dict[str, Any] = {
    "showgrid": True,
    "gridcolor": "#e4e4e4",
    "zeroline": True,
    "zerolinecolor": "#bbb",
    "showline": True,
    "linecolor": "#999",
    "ticks": "outside",
    "exponentformat": "none",
    "separatethousands": False,
}
"""Axis style of every axis: grid, plain numbers (``2110``, never ``2.11e+3`` or ``2.11k``)."""


def axis(title: str, **extra: Any) -> dict[str, Any]:
    """A layout axis with ``title`` (name and unit, e.g. ``"speed [km/h]"``) in the common style."""
    return {**AXIS, "title": {"text": title, "standoff": 6}, **extra}


def envelope(x: npt.ArrayLike, y: npt.ArrayLike, limit: int = MAX_LINE_POINTS) -> tuple[F64, F64]:
    """``(x, y)`` reduced for drawing: the minimum and maximum of each of ``limit // 2`` buckets, in order.

    Keeping each bucket's extremes keeps every peak an engineer looks for, where plain striding would
    lose them. NaN samples are skipped unless a whole bucket is NaN (kept: it breaks the line there).
    """
    xa = np.asarray(x, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    n = len(ya)
    if n <= limit:
        return xa, ya
    buckets = limit // 2
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    width = int(np.max(np.diff(edges)))
    idx = np.minimum(edges[:-1, None] + np.arange(width)[None, :], edges[1:, None] - 1)
    block = ya[idx]
    finite = np.isfinite(block)
    lo = np.where(finite, block, np.inf).argmin(axis=1)
    hi = np.where(finite, block, -np.inf).argmax(axis=1)
    rows = np.arange(buckets)
    pick = np.stack([idx[rows, np.minimum(lo, hi)], idx[rows, np.maximum(lo, hi)]], axis=1).ravel()
    return xa[pick], ya[pick]


def stride(n: int, limit: int = MAX_SCATTER) -> slice:
    """An even stride keeping at most ``limit`` of ``n`` samples (scatter plots)."""
    return slice(None, None, max(1, math.ceil(n / limit)))


def line(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    name: str,
    colour: str | None = None,
    *,
    width: float = 1.2,
    reduce: bool = True,
    **extra: Any,
) -> dict[str, Any]:
    """A line trace (reduced by :func:`envelope` unless ``reduce`` is False); ``extra`` goes to the
    trace as is (``xaxis``/``yaxis`` for subplots, ``legendgroup``, ``dash`` via ``line``…)."""
    xs, ys = envelope(x, y) if reduce else (np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    style: dict[str, Any] = {"width": width}
    if colour is not None:
        style["color"] = colour
    style.update(extra.pop("line", {}))
    return {"type": "scatter", "mode": "lines", "x": xs, "y": ys, "name": name, "line": style, **extra}


def markers(
    x: npt.ArrayLike, y: npt.ArrayLike, name: str, colour: str | None = None, *, size: float = 4.0, **extra: Any
) -> dict[str, Any]:
    """A marker trace (no reduction: stride the inputs first, see :func:`stride`)."""
    style: dict[str, Any] = {"size": size}
    if colour is not None:
        style["color"] = colour
    style.update(extra.pop("marker", {}))
    return {
        "type": "scatter",
        "mode": "markers",
        "x": np.asarray(x, dtype=np.float64),
        "y": np.asarray(y, dtype=np.float64),
        "name": name,
        "marker": style,
        **extra,
    }


def grid_layout(rows: int, cols: int = 1, *, shared_x: bool = False, **extra: Any) -> dict[str, Any]:
    """Layout of a ``rows`` × ``cols`` grid of subplots (plotly's ``layout.grid``), axes styled; with
    ``shared_x`` every x axis zooms with the first (``matches: "x"``). Traces pick their cell with
    ``xaxis="x2"``/``yaxis="y2"`` etc. (cells numbered row by row from 1)."""
    layout: dict[str, Any] = {"grid": {"rows": rows, "columns": cols, "pattern": "independent"}}
    for k in range(1, rows * cols + 1):
        suffix = "" if k == 1 else str(k)
        layout[f"xaxis{suffix}"] = {**AXIS, **({"matches": "x"} if shared_x and k > 1 else {})}
        layout[f"yaxis{suffix}"] = dict(AXIS)
    layout.update(extra)
    return layout


def titled(layout: dict[str, Any], **titles: str) -> dict[str, Any]:
    """``layout`` with axis titles set: ``titled(lay, xaxis="distance [m]", yaxis2="Fz [kN]")``."""
    for key, text in titles.items():
        layout.setdefault(key, dict(AXIS))["title"] = {"text": text, "standoff": 6}
    return layout


# ----------------------------------------------------------------------------------- page output
def _decimals(f: F64, finite: npt.NDArray[np.bool_]) -> int:
    """Decimals kept of the float array ``f`` (finite entries ``finite``): :data:`DIGITS` significant digits
    of its largest magnitude, at most 12."""
    mag = np.abs(np.where(finite, f, 0.0))
    scale = np.max(mag) if mag.size else 0.0
    # One decimal count for the array (from its largest magnitude) keeps the text short and exact enough.
    decimals = int(max(0, DIGITS - 1 - math.floor(math.log10(scale)))) if scale > 0 else 0
    return min(decimals, 12)


def _rounded(a: npt.NDArray[Any]) -> list[Any]:
    """An array as a list with :data:`DIGITS` significant digits, NaN/inf as ``None`` (JSON null: a gap)."""
    if a.dtype.kind not in "fc":
        return a.tolist()  # type: ignore[no-any-return]
    f = np.asarray(a, dtype=np.float64)
    finite = np.isfinite(f)
    out: list[Any] = np.round(np.where(finite, f, 0.0), _decimals(f, finite)).tolist()
    if not finite.all():
        for i in np.flatnonzero(~finite).tolist():  # one iteration per missing sample
            out[i] = None
    return out


def _jsonable(value: Any, arrays: list[F64] | None = None) -> Any:
    """``value`` in JSON types; numpy arrays rounded (:func:`_rounded`), or, with ``arrays``, each 1-D float
    array appended to it and replaced by the placeholder ``"\\x00<index>"`` (:func:`_compiled_json`)."""
    if isinstance(value, np.ndarray):
        if arrays is not None and value.dtype.kind == "f" and value.ndim == 1:
            arrays.append(np.asarray(value, np.float64))
            return f"{_SLOT}{len(arrays) - 1}"
        return _rounded(value)
    if isinstance(value, dict):
        return {k: _jsonable(v, arrays) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v, arrays) for v in value]
    if isinstance(value, np.floating | float):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


COMPILED_MIN_NUMBERS = 1_000_000
"""Pages (or figures) with at least this many numbers in their float arrays are written by the compiled
kernel (:func:`suspension_analysis.report.kernels.json_arrays`, the same text as ``json``): an hour's session
has ~2.2 M of them (~0.7 s in ``json``, whose per-float ``repr`` dominates; ~0.1 s compiled); a few laps'
figures have ~0.5 M and keep ``json`` (numba's import and loading cost ~0.25 s per process)."""


def plot_json(plot: Plot, compiled: bool | None = None) -> str:
    """The figure as JSON text safe inside a ``<script>`` element (``</`` escaped).

    ``compiled``: the 1-D float arrays written by :func:`suspension_analysis.report.kernels.json_arrays`
    (the same text); None: from :data:`COMPILED_MIN_NUMBERS` numbers (:func:`compiled_json_for`)."""
    data, layout = plot.data, _merged(BASE_LAYOUT, plot.layout)
    if compiled is None:
        compiled = compiled_json_for([plot])
    if compiled:
        arrays: list[F64] = []
        skeleton = {"data": _jsonable(data, arrays), "layout": _jsonable(layout, arrays)}
        text = _compiled_json(skeleton, arrays)
        if text is not None:
            return text
    spec = {"data": _jsonable(data), "layout": _jsonable(layout)}
    return json.dumps(spec, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def compiled_json_for(plots: Sequence[Plot]) -> bool:
    """Whether the JSON of ``plots`` (a page's) is written by the compiled kernel: from
    :data:`COMPILED_MIN_NUMBERS` numbers in all, where numba is installed."""
    numbers = sum(_float_count(p.data) + _float_count(p.layout) for p in plots)
    return numbers >= COMPILED_MIN_NUMBERS and jit_available()


def _float_count(value: Any) -> int:
    """Numbers in the float arrays anywhere in ``value`` (dicts, lists, tuples)."""
    if isinstance(value, np.ndarray):
        return value.size if value.dtype.kind == "f" else 0
    if isinstance(value, dict):
        return sum(_float_count(v) for v in value.values())
    if isinstance(value, list | tuple):
        return sum(_float_count(v) for v in value)
    return 0


_SLOT = "\x00"
"""Prefix of the placeholder strings standing for float arrays in the skeleton of :func:`_compiled_json`."""


def _compiled_json(skeleton: dict[str, Any], arrays: list[F64]) -> str | None:
    """:func:`plot_json`'s text: ``skeleton`` through ``json`` with each placeholder (``"\\u0000<i>"``) replaced
    by the text of ``arrays[i]`` from the compiled kernel; None where the kernel declines (huge values)."""
    from suspension_analysis.report.kernels import JSON_MAX_CHARS, json_arrays  # noqa: PLC0415

    text = json.dumps(skeleton, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    if not arrays:
        return text
    values = np.concatenate(arrays) if len(arrays) > 1 else arrays[0]
    starts = np.zeros(len(arrays) + 1, np.int64)
    np.cumsum([a.size for a in arrays], out=starts[1:])
    decimals = np.array([_decimals(a, np.isfinite(a)) for a in arrays], np.int64)
    out = np.empty(values.size * JSON_MAX_CHARS + 2 * len(arrays), np.uint8)
    ends = np.empty(len(arrays), np.int64)
    if not json_arrays(values, starts, decimals, out, ends):
        return None
    body = out[: ends[-1]].tobytes().decode("ascii")
    parts = text.split('"\\u0000')  # one part per placeholder after the first: "<i>", then the rest
    pieces = [parts[0]]
    begin = np.concatenate([[0], ends[:-1]]).tolist()
    for part in parts[1:]:  # one iteration per float array of the figure
        i_text, rest = part.split('"', 1)
        i = int(i_text)
        pieces.append(body[begin[i] : int(ends[i])])
        pieces.append(rest)
    return "".join(pieces)


PACKED_TYPE = "application/gzip-base64"
"""``type`` of a ``<script>`` element holding gzip-compressed, base64-encoded text (a figure's JSON,
plotly.js itself), unpacked in the browser by :data:`PAGE_JS` (``DecompressionStream``)."""


PACK_LEVEL = 4
"""gzip level of :func:`pack`. On an hour's figures (22 MB of JSON): level 4 takes 0.25 s and packs them to
7.96 MB, level 6 1.03 s and 7.32 MB, level 1 0.15 s and 8.99 MB (plotly.js: 1.53, 1.47 and 1.71 MB)."""


def pack(text: str) -> str:
    """``text`` gzip-compressed (:data:`PACK_LEVEL`) and base64-encoded, for a :data:`PACKED_TYPE` script
    element.

    Figure JSON and plotly.js compress 3-4x: the page stays a few MB where the plain text would be
    about ten, and the browser unpacks each figure only when it draws it. ``mtime=0`` keeps the page
    byte-identical between runs."""
    return base64.b64encode(gzip.compress(text.encode("utf-8"), compresslevel=PACK_LEVEL, mtime=0)).decode("ascii")


def unpack(packed: str) -> str:
    """The text of a :data:`PACKED_TYPE` element (the inverse of :func:`pack`)."""
    return gzip.decompress(base64.b64decode(packed.strip())).decode("utf-8")


def plot_html(plot: Plot, plot_id: str, packed: str | None = None) -> str:
    """The page element of one figure: an empty ``div.plot`` (drawn by :data:`PAGE_JS`) and its spec,
    packed (:func:`pack`; ``packed``: that text, already made)."""
    link = f' data-link="{plot.link}"' if plot.link else ""
    spec = pack(plot_json(plot)) if packed is None else packed
    return (
        f'<div class="plot" id="{plot_id}"{link} style="height:{plot.height_px}px"></div>'
        f'<script type="{PACKED_TYPE}" id="{plot_id}-spec">{spec}</script>'
    )


@cache
def plotly_js() -> str:
    """plotly.js (minified) from the installed ``plotly`` package, to embed in a page.

    Raises:
        ReportError: the ``plotly`` package (pinned in requirements.lock) is not installed.
    """
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise ReportError("the plotly package is not installed (needed for the report's figures): run scripts/setup.sh")
    path = Path(next(iter(spec.submodule_search_locations))) / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise ReportError(f"plotly.js is missing from the plotly package ({path})")
    return path.read_text(encoding="utf-8").replace("</script", "<\\/script")


PLOT_CSS = """
.plot{width:100%;min-height:120px;border:1px solid #eee;margin:4px 0}
.plot:not([data-rendered])::before{content:"figure loads when scrolled to";color:#999;font-size:.8em;
padding:6px;display:block}
@media print{.plot{break-inside:avoid}}
"""
"""Styles of the figure elements."""

PAGE_JS = r"""
(function () {
  "use strict";
  var CONFIG = {responsive: true, displaylogo: false, scrollZoom: true,
                modeBarButtonsToRemove: ["select2d", "lasso2d"]};
  var PACKED = "application/gzip-base64";
  var rendered = 0, failed = 0;
  function inflate(b64) {
    var bin = atob(b64.trim()), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) { bytes[i] = bin.charCodeAt(i); }
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }
  var library = (function () {
    var el = document.getElementById("plotly-js");
    if (!el) { return Promise.resolve(); }
    // Indirect eval runs the bundle in the global scope, as a <script> would (defines window.Plotly).
    return inflate(el.textContent).then(function (code) { (0, eval)(code); });
  })();
  function spec(div) {
    var el = document.getElementById(div.id + "-spec");
    var text = el.type === PACKED ? inflate(el.textContent) : Promise.resolve(el.textContent);
    return text.then(JSON.parse);
  }
  function linked(div) {
    var group = div.getAttribute("data-link");
    if (!group) { return []; }
    return Array.prototype.filter.call(document.querySelectorAll('.plot[data-link="' + group + '"]'),
      function (d) { return d !== div && d.getAttribute("data-rendered") === "1"; });
  }
  function subplots(div) { return Object.keys(div._fullLayout._plots || {}); }
  function xRange(ev) {
    // Any x axis of the figure (its x axes zoom together): "xaxis.range[0]", "xaxis2.range[0]", ...
    for (var key in ev) {
      var m = /^(xaxis\d*)\.range\[0\]$/.exec(key);
      if (m) { return {"xaxis.range": [ev[key], ev[m[1] + ".range[1]"]]}; }
      if (/^xaxis\d*\.autorange$/.test(key) && ev[key]) { return {"xaxis.autorange": true}; }
    }
    return null;
  }
  function link(div) {
    var busy = false;
    div.on("plotly_hover", function (ev) {
      if (busy || !ev.points || !ev.points.length) { return; }
      var x = ev.points[0].x;
      busy = true;
      linked(div).forEach(function (d) {
        try { Plotly.Fx.hover(d, {xval: x}, subplots(d)); } catch (e) { /* no data at that x */ }
      });
      busy = false;
    });
    div.on("plotly_unhover", function () { linked(div).forEach(function (d) { Plotly.Fx.unhover(d); }); });
    div.on("plotly_relayout", function (ev) {
      var upd = xRange(ev);
      if (busy || !upd) { return; }
      busy = true;
      Promise.all(linked(div).map(function (d) { return Plotly.relayout(d, upd); }))
        .then(function () { busy = false; });
    });
  }
  function draw(div) {
    if (div.getAttribute("data-rendered")) { return Promise.resolve(); }
    div.setAttribute("data-rendered", "0");
    return library.then(function () { return spec(div); }).then(function (s) {
      return Plotly.newPlot(div, s.data, s.layout, CONFIG);
    }).then(function () {
      div.setAttribute("data-rendered", "1");
      rendered += 1;
      document.body.setAttribute("data-plots-rendered", String(rendered));
      link(div);
    }).catch(function (e) {
      div.setAttribute("data-rendered", "failed");
      failed += 1;
      document.body.setAttribute("data-plots-failed", String(failed));
      div.textContent = "This figure could not be drawn: " + e;
      console.error("figure " + div.id + " could not be drawn: " + e);
    });
  }
  function all() {
    return Promise.all(Array.prototype.map.call(document.querySelectorAll(".plot"), draw));
  }
  window.suspensionPlots = {drawAll: all, draw: draw, ready: library};
  window.addEventListener("beforeprint", all);
  document.addEventListener("DOMContentLoaded", function () {
    var plots = document.querySelectorAll(".plot");
    document.body.setAttribute("data-plots", String(plots.length));
    if (location.hash === "#all" || !("IntersectionObserver" in window)) { all(); return; }
    var io = new IntersectionObserver(function (entries) {
      entries.forEach(function (e) { if (e.isIntersecting) { io.unobserve(e.target); draw(e.target); } });
    }, {rootMargin: "800px 0px"});
    Array.prototype.forEach.call(plots, function (p) { io.observe(p); });
  });
})();
"""
"""Draws the page's figures on demand and links the cursors and x zoom of figures sharing a link.

plotly.js and the figures' specs are unpacked in the browser (:func:`pack`). Sets ``data-plots``
(figures on the page), ``data-plots-rendered`` (drawn so far) and ``data-plots-failed`` (figures that
could not be drawn: each also logs a console error and says so in its place) on ``<body>``."""


def page_scripts() -> str:
    """The ``<script>`` elements a page with figures needs in its ``<head>``: plotly.js (packed) and
    :data:`PAGE_JS`."""
    return f'<script type="{PACKED_TYPE}" id="plotly-js">{packed_plotly_js()}</script><script>{PAGE_JS}</script>'


@cache
def packed_plotly_js() -> str:
    """:func:`plotly_js` packed (:func:`pack`; about 0.2 s, so once per process)."""
    return pack(plotly_js())
