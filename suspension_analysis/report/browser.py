"""Headless Chromium for checking and screenshotting pages (tests, README screenshot), no network.

Chromium runs with a fresh profile folder and the flags that keep it off the network (no background
requests, component updates, sync or QUIC); pages are local files or a 127.0.0.1 server.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")

QUIET_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--disable-quic",
    "--disable-extensions",
    "--disable-default-apps",
    "--hide-scrollbars",
    "--mute-audio",
)

CHECK_SCRIPT = """<script>
window.__errors = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  var what = t && (t.src || t.href);
  window.__errors.push(String(e.message || (what ? 'failed to load ' + what.slice(0, 80) : 'error')));
}, true);
(function () {
  var original = console.error;
  console.error = function () {
    window.__errors.push('console.error: ' + Array.prototype.map.call(arguments, String).join(' ').slice(0, 200));
    return original.apply(console, arguments);
  };
})();
window.addEventListener('load', function () {
  var waited = 0;
  function report() {
    var plots = Number(document.body.getAttribute('data-plots') || 0);
    var drawn = Number(document.body.getAttribute('data-plots-rendered') || 0)
      + Number(document.body.getAttribute('data-plots-failed') || 0);
    if (drawn < plots && waited < 20000) { waited += 100; setTimeout(report, 100); return; }
    var imgs = Array.prototype.slice.call(document.images);
    var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
    var divs = Array.prototype.slice.call(document.querySelectorAll('.plot'));
    var r = {images: imgs.length, rendered: imgs.length - bad.length,
             broken: bad.map(function (i) { return i.alt || '?'; }), errors: window.__errors,
             plots: divs.length,
             plots_drawn: divs.filter(function (d) { return d.querySelector('svg.main-svg'); }).length,
             traces: divs.map(function (d) { return (d.data || []).length; }),
             waited_ms: waited};
    var pre = document.createElement('pre');
    pre.id = 'headless-check';
    pre.textContent = JSON.stringify(r);
    document.body.appendChild(pre);
  }
  report();
});
</script>"""
"""Injected into a copy of a page: records load and console errors, whether every <img> decoded and,
once every interactive figure is drawn (or 20 s of virtual time passed), how many were drawn."""


def find_chromium() -> Path | None:
    """The Chromium executable, or None when none is installed."""
    for c in CHROMIUM_CANDIDATES:
        if Path(c).is_file():
            return Path(c)
    found = shutil.which("chromium")
    return Path(found) if found else None


def _run(args: list[str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed")
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        cmd = [str(exe), *QUIET_FLAGS, f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)


def dump_dom(url: str, budget_ms: int = 5000, timeout_s: float = 90.0) -> str:
    """The DOM after the page loaded and ran ``budget_ms`` of (virtual) time."""
    out = _run([f"--virtual-time-budget={budget_ms}", "--dump-dom", url], timeout_s)
    return out.stdout


def screenshot(
    url: str, png: Path, width: int = 1400, height: int = 2000, budget_ms: int = 3000, timeout_s: float = 90.0
) -> Path:
    """Save a PNG screenshot of ``url`` (the first ``height`` pixels) to ``png``."""
    _run(
        [
            f"--window-size={width},{height}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={png.resolve()}",
            url,
        ],
        timeout_s,
    )
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot for {url}")
    return png


def check_page(html_file: Path, work_dir: Path, budget_ms: int = 25000) -> dict[str, Any]:
    """Open a copy of ``html_file`` with :data:`CHECK_SCRIPT` injected, every figure drawn (``#all``);
    returns the check's result: ``images`` (count), ``rendered`` (decoded with a width), ``broken``
    (alt texts), ``errors``, ``plots`` (figure elements), ``plots_drawn`` (with plotly's SVG) and
    ``traces`` (per figure)."""
    text = html_file.read_text(encoding="utf-8")
    text = re.sub(r"<head>", lambda _: "<head>" + CHECK_SCRIPT, text, count=1)
    copy = work_dir / f"check_{html_file.name}"
    copy.write_text(text, encoding="utf-8")
    dom = dump_dom(copy.resolve().as_uri() + "#all", budget_ms, timeout_s=240.0)
    m = re.search(r'<pre id="headless-check">(.*?)</pre>', dom, re.S)
    if m is None:
        raise RuntimeError("the check script did not run (page failed to load?)")
    raw = m.group(1).replace("&quot;", '"').replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")
    result: dict[str, Any] = json.loads(raw)
    return result
