"""What both viewer pages share: the page frame, escaping, relative links, tables and SVG line plots."""

from __future__ import annotations

import html
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

# Tableau 10: distinguishable lines for up to ten dimensions, then they repeat.
COLOURS = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7", "#9c755f",
           "#bab0ac")
PLOT_POINTS = 400  # more samples than pixels across a plot only make the page heavier

CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em auto;max-width:1180px;padding:0 1em;color:#222}
h1{font-size:1.5em;margin:0 0 .2em} h2{font-size:1.25em;margin:1.2em 0 .4em;border-bottom:1px solid #ddd}
h3{margin:.2em 0} .muted{color:#666} code{background:#f3f3f3;padding:0 .2em}
table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ddd;padding:2px 8px;text-align:left;font-size:13px}
td.n{text-align:right;font-variant-numeric:tabular-nums}
.badge{display:inline-block;border-radius:3px;padding:0 .5em;color:#fff;font-weight:600}
.ok{background:#2e7d32} .bad{background:#c62828} .warn{background:#ef6c00} .skip{background:#888}
.card{border:1px solid #ddd;border-radius:4px;padding:.6em;margin:.8em 0}
.top>div{flex:1 1 440px;max-width:580px} .legend{max-width:340px} .narrow{max-width:480px}
.index{font-size:12px} .meta{font-size:12px;margin:.2em 0 .4em}
.row{display:flex;flex-wrap:wrap;gap:.8em 1em;align-items:flex-start} .row h2{margin-top:.6em}
figure{margin:0} figcaption{font-size:12px;color:#555}
video{background:#000;min-width:160px;image-rendering:pixelated}
svg.plot{background:#fafafa;border:1px solid #e4e4e4} .legend span{margin-right:.7em;font-size:11px;white-space:nowrap}
.legend i{display:inline-block;width:10px;height:3px;margin-right:3px;vertical-align:middle}
.alert{color:#c62828;font-size:12px;max-width:200px}
"""

# Each <video data-start data-end> is one episode inside an MP4 that holds several: the #t=
# fragment starts it there; this stops it at its end and replays from its start. The marks
# (data-ready, data-video-width, data-rgb, data-natural-width, data-drawn) let a headless browser
# (tests/view) see that every video decoded and every plot was laid out.
SCRIPT = """
(function () {
  function span(v) {
    var start = +v.dataset.start, end = +v.dataset.end, frame = 1 / (+v.dataset.fps || 30);
    // pause on the span's last frame, as soon as it is presented (else by the coarser clock), and
    // show it: the clock may lag the frame a little. Only a playing video is stopped: no seek loop.
    function stop(t) { if (!v.paused && !v.seeking && t > end - frame) { v.pause(); v.currentTime = end; } }
    v.addEventListener('play', function () {  // replay from the span's start
      if (v.currentTime > end - frame || v.currentTime < start - frame) v.currentTime = start;
    });
    if (v.requestVideoFrameCallback) {
      var each = function (now, m) { stop(m.mediaTime); v.requestVideoFrameCallback(each); };
      v.requestVideoFrameCallback(each);
    }
    v.addEventListener('timeupdate', function () { stop(v.currentTime); });
  }
  function mark(v) { v.dataset.ready = '1'; v.dataset.videoWidth = v.videoWidth; }
  function rgb(v) {  // the mean colour shown; file:// pages may not read pixels unless the browser allows it
    try {
      var c = document.createElement('canvas'); c.width = v.videoWidth; c.height = v.videoHeight;
      var g = c.getContext('2d'); g.drawImage(v, 0, 0);
      var d = g.getImageData(0, 0, c.width, c.height).data, s = [0, 0, 0];
      for (var i = 0; i < d.length; i += 4) { s[0] += d[i]; s[1] += d[i + 1]; s[2] += d[i + 2]; }
      return s.map(function (x) { return (x / (d.length / 4)).toFixed(1); }).join(',');
    } catch (e) { return ''; }
  }
  // then(time) once v shows the frame that holds time t (a paused video's frame is drawable only
  // once presented, and a video of a shared file may first present its frame 0): at the first
  // frame presented there, or, where a callback for an earlier frame raced the seek and the next
  // frame came before it asked again, half a second after with the time unknown (null).
  function shown(v, t, then) {
    var done = false, from = t - 1 / (+v.dataset.fps || 30);
    function finish(time) { if (!done) { done = true; then(time); } }
    function frame(now, m) {
      if (m.mediaTime > from) return finish(m.mediaTime);
      v.requestVideoFrameCallback(frame);
      setTimeout(function () { if (!v.seeking && v.readyState >= 2 && v.currentTime > from) finish(null); }, 500);
    }
    if (v.requestVideoFrameCallback) v.requestVideoFrameCallback(frame);
  }
  window.roboView = {rgb: rgb, shown: shown};  // for tests that read a page's frames
  document.querySelectorAll('video').forEach(function (v) {
    if (v.dataset.start) span(v);
    if (v.readyState >= 2) mark(v); else v.addEventListener('loadeddata', function () { mark(v); });
    shown(v, +v.dataset.start || 0, function (time) {
      if (time !== null) v.dataset.mediaTime = time.toFixed(4);
      v.dataset.rgb = rgb(v);
    });
    v.addEventListener('error', function () {
      v.dataset.error = v.error ? String(v.error.code) : '?';
      var p = document.createElement('p'); p.className = 'alert';
      p.textContent = 'this browser cannot play ' + v.getAttribute('src').split('#')[0] +
        ' (codec ' + (v.dataset.codec || '?') + ')';
      v.after(p);
    }, true);
    // The tags say preload="none" so that loading starts only here, after the listeners: else a
    // video could load and present its frame before them, and no event or frame would come again.
    if (v.preload === 'none') { v.preload = 'metadata'; v.load(); }
  });
  document.querySelectorAll('img').forEach(function (img) {
    function seen() { img.dataset.naturalWidth = img.naturalWidth; }
    if (img.complete) seen(); else img.addEventListener('load', seen);
  });
  document.querySelectorAll('svg.plot').forEach(function (s) {
    var w = 0;
    s.querySelectorAll('polyline').forEach(function (p) { w = Math.max(w, p.getBBox().width); });
    s.dataset.drawn = w > 0 ? '1' : '0';
  });
})();
"""


def esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def page(title: str, body: str) -> str:
    """A whole self-contained page: no external stylesheet, script or font, so it works offline."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">\n<title>{esc(title)}</title>\n'
            f'<meta name="generator" content="robo view">\n<style>{CSS}</style></head>\n<body>\n{body}\n'
            f'<script>{SCRIPT}</script>\n</body></html>\n')


def href(target: Path, page_dir: Path) -> str:
    """`target` as a link relative to the folder of the page, so the page works from file:// and
    keeps working when the project moves (absolute paths would also leak into committed pages).
    abspath, not resolve: a DVC-linked file must not turn into a path inside the cache."""
    try:
        rel = os.path.relpath(os.path.abspath(target), os.path.abspath(page_dir))
    except ValueError:  # another drive (Windows): no relative path exists
        return Path(os.path.abspath(target)).as_uri()
    return quote(Path(rel).as_posix())


def badge(text: str, kind: str) -> str:
    return f'<span class="badge {kind}">{esc(text)}</span>'


STATUS = {"ok": "ok", "error": "bad", "warning": "warn"}  # a validation status -> its badge's colour


def status_badge(status: str) -> str:
    return badge(status, STATUS.get(status, "skip"))


def pct(v: Any) -> str:
    return f"{v:.0%}" if isinstance(v, (int, float)) and not isinstance(v, bool) else "–"


def fmt(v: Any) -> str:
    """A figure for a table cell: short floats, JSON for anything nested."""
    if isinstance(v, bool) or v is None:
        return "–" if v is None else ("yes" if v else "no")
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (dict, list)):
        return json.dumps(v, separators=(", ", ": "))
    return str(v)


class Markup(str):
    """A string that is already HTML (table() leaves it unescaped)."""


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], numeric: Sequence[int] = ()) -> str:
    """An HTML table; cells are escaped unless they are already markup (a `Markup` string)."""
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            text = cell if isinstance(cell, Markup) else esc(cell)
            cells.append(f'<td class="n">{text}</td>' if i in numeric else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>\n" + "\n".join(body) + "</table>\n"


def legend(names: Sequence[str]) -> str:
    items = "".join(f'<span><i style="background:{COLOURS[i % len(COLOURS)]}"></i>{esc(n)}</span>'
                    for i, n in enumerate(names))
    return f'<div class="legend">{items}</div>'


def line_plot(values: np.ndarray, names: Sequence[str], lo: float, hi: float, title: str, feature: str,
              width: int = 340, height: int = 150) -> str:
    """An inline SVG: one polyline per column of `values` (T, D) against the frame index, on the
    y range [lo, hi] (shared by the episodes of a page, so their plots compare at a glance)."""
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    n, dims = values.shape
    left, right, top, bottom = 44, 6, 16, 16
    w, h = width - left - right, height - top - bottom
    if not hi > lo:
        lo, hi = lo - 1.0, hi + 1.0
    step = max(1, -(-n // PLOT_POINTS))
    rows = np.unique(np.r_[np.arange(0, n, step), n - 1]) if n else np.zeros(0, int)
    xs = left + (rows / max(n - 1, 1)) * w
    lines = []
    for d in range(dims):
        ys = top + (1 - (np.nan_to_num(values[rows, d], nan=lo) - lo) / (hi - lo)) * h
        points = " ".join(f"{x:.1f},{y:.1f}" for x, y in zip(xs, ys, strict=True))
        name = names[d] if d < len(names) else f"{feature}[{d}]"
        lines.append(f'<polyline fill="none" stroke="{COLOURS[d % len(COLOURS)]}" stroke-width="1.3" '
                     f'points="{points}"><title>{esc(name)}</title></polyline>')
    axes = (f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#ccc"/>'
            f'<text x="{left - 4}" y="{top + 4}" text-anchor="end" font-size="10">{hi:.3g}</text>'
            f'<text x="{left - 4}" y="{top + h}" text-anchor="end" font-size="10">{lo:.3g}</text>'
            f'<text x="{left}" y="{height - 3}" font-size="10">0</text>'
            f'<text x="{left + w}" y="{height - 3}" text-anchor="end" font-size="10">frame {max(n - 1, 0)}</text>'
            f'<text x="{left}" y="11" font-size="11" font-weight="600">{esc(title)}</text>')
    return (f'<svg class="plot" data-feature="{esc(feature)}" width="{width}" height="{height}" '
            f'viewBox="0 0 {width} {height}" xmlns="http://www.w3.org/2000/svg">{axes}{"".join(lines)}</svg>')
