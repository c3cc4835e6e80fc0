"""Inline SVG plots for the HTML flight report: time series, an x-y track, bars, an event lane.

No plotting library: the report must open anywhere with no network and no install, and the
simulator's core dependencies do not include matplotlib. Each function returns one ``<svg>``
element (a string) with its axes, ticks, legend and data; long series are thinned to a min/max
envelope per pixel column (:func:`envelope`) so a spike survives and the file stays small.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

import numpy as np

PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f")
WIDTH, HEIGHT = 900, 230
MARGIN_L, MARGIN_R, MARGIN_T, MARGIN_B = 64, 16, 28, 36
MAX_BUCKETS = 600  # envelope columns per series (about one per pixel of the plot area)


@dataclass(frozen=True, slots=True)
class Series:
    """One line: ``y`` against the plot's ``x`` (same length), a legend ``label``, optional colour."""

    label: str
    y: np.ndarray
    color: str | None = None
    dashed: bool = False


@dataclass(frozen=True, slots=True)
class Marker:
    """A vertical line at ``x`` (an event), coloured by severity, with a tooltip."""

    x: float
    text: str
    color: str = "#888888"


def nice_ticks(lo: float, hi: float, target: int = 6) -> list[float]:
    """Round tick values (1, 2, 5 x 10^k steps) covering ``[lo, hi]``."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(1, target)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw)
    digits = max(0, -math.floor(math.log10(step))) + 1
    k0, k1 = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    # k * step, rounded: no 12.399999999 from adding steps up
    return [round(k * step, digits) + 0.0 for k in range(k0, k1 + 1)]


def _fmt_tick(v: float, ticks: Sequence[float]) -> str:
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
    digits = max(0, -math.floor(math.log10(step))) if step > 0 else 0
    return f"{v:.{digits}f}"


def envelope(x: np.ndarray, y: np.ndarray, buckets: int = MAX_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """Thin ``(x, y)`` to at most ``2 * buckets`` points: the min and the max of each bucket, in
    time order (the line keeps every excursion; NaN samples are dropped)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n <= 2 * buckets:
        return x, y
    edges = np.linspace(0, n, buckets + 1).astype(int)
    xs: list[float] = []
    ys: list[float] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        seg = y[a:b]
        i, j = int(np.argmin(seg)), int(np.argmax(seg))
        for k in sorted({i, j}):
            xs.append(float(x[a + k]))
            ys.append(float(seg[k]))
    return np.asarray(xs), np.asarray(ys)


def _range(values: Sequence[np.ndarray], pad: float = 0.05) -> tuple[float, float]:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if len(v)]
    if not finite:
        return 0.0, 1.0
    lo = float(min(v.min() for v in finite))
    hi = float(max(v.max() for v in finite))
    if hi - lo < 1e-9 * max(1.0, abs(hi)):
        span = max(abs(hi) * 0.05, 0.5)
        return lo - span, hi + span
    d = (hi - lo) * pad
    return lo - d, hi + d


def _area(fr: _Frame) -> str:
    """The white plot area with its border."""
    return (
        f'<rect x="{MARGIN_L}" y="{MARGIN_T}" width="{fr.pw}" height="{fr.ph}" fill="#ffffff" '
        'stroke="#bbbbbb"/>'
    )


class _Frame:
    """Maps data to pixels and draws the axes of one plot."""

    def __init__(self, xr: tuple[float, float], yr: tuple[float, float], width: int, height: int) -> None:
        self.x0, self.x1 = xr
        self.y0, self.y1 = yr
        self.w, self.h = width, height
        self.pw = width - MARGIN_L - MARGIN_R
        self.ph = height - MARGIN_T - MARGIN_B

    def px(self, x: np.ndarray | float) -> np.ndarray | float:
        return MARGIN_L + (np.asarray(x) - self.x0) / (self.x1 - self.x0) * self.pw

    def py(self, y: np.ndarray | float) -> np.ndarray | float:
        return MARGIN_T + (self.y1 - np.asarray(y)) / (self.y1 - self.y0) * self.ph

    def axes(self, xlabel: str, ylabel: str) -> list[str]:
        out = [_area(self)]
        xt = nice_ticks(self.x0, self.x1, 8)
        for v in xt:
            x = float(self.px(v))
            out.append(
                f'<line x1="{x:.1f}" y1="{MARGIN_T}" x2="{x:.1f}" y2="{MARGIN_T + self.ph}" class="grid"/>'
            )
            y = MARGIN_T + self.ph + 14
            out.append(f'<text x="{x:.1f}" y="{y}" text-anchor="middle">{_fmt_tick(v, xt)}</text>')
        yt = nice_ticks(self.y0, self.y1, 5)
        for v in yt:
            y = float(self.py(v))
            out.append(
                f'<line x1="{MARGIN_L}" y1="{y:.1f}" x2="{MARGIN_L + self.pw}" y2="{y:.1f}" class="grid"/>'
            )
            out.append(
                f'<text x="{MARGIN_L - 6}" y="{y + 4:.1f}" text-anchor="end">{_fmt_tick(v, yt)}</text>'
            )
        out.append(
            f'<text x="{MARGIN_L + self.pw / 2:.0f}" y="{self.h - 4}" text-anchor="middle" class="label">'
            f"{escape(xlabel)}</text>"
        )
        out.append(
            f'<text x="14" y="{MARGIN_T + self.ph / 2:.0f}" text-anchor="middle" class="label" '
            f'transform="rotate(-90 14 {MARGIN_T + self.ph / 2:.0f})">{escape(ylabel)}</text>'
        )
        return out


def _polyline(frame: _Frame, x: np.ndarray, y: np.ndarray, color: str, dashed: bool) -> str:
    """A polyline, broken where the data has NaN gaps."""
    parts = []
    ok = np.isfinite(x) & np.isfinite(y)
    # split into runs of finite samples
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return ""
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    dash = ' stroke-dasharray="6 4"' if dashed else ""
    for run in np.split(idx, breaks):
        px, py = frame.px(x[run]), frame.py(y[run])
        pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py, strict=True))
        parts.append(f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="1.4"{dash}/>')
    return "".join(parts)


def _legend(items: Sequence[tuple[str, str]], width: int) -> list[str]:
    out = []
    x = MARGIN_L
    for label, color in items:
        out.append(f'<rect x="{x}" y="8" width="12" height="4" fill="{color}"/>')
        out.append(f'<text x="{x + 16}" y="14">{escape(label)}</text>')
        x += 22 + 7 * len(label)
        if x > width - 80:
            break
    return out


def _svg(width: int, height: int, body: list[str], title: str, kind: str) -> str:
    # as wide as the page, never wider than drawn (a square track would otherwise fill the screen)
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" class="plot" data-plot="{escape(kind)}" '
        f'viewBox="0 0 {width} {height}" width="100%" style="max-width:{width}px" role="img" '
        f'aria-label="{escape(title)}">'
        f"<title>{escape(title)}</title>" + "".join(body) + "</svg>"
    )


def time_plot(
    t: np.ndarray,
    series: Sequence[Series],
    ylabel: str,
    title: str,
    kind: str,
    markers: Sequence[Marker] = (),
    xlabel: str = "simulation time [s]",
    width: int = WIDTH,
    height: int = HEIGHT,
) -> str:
    """Lines of ``series`` against time ``t`` [s], with event ``markers`` as vertical lines."""
    thinned = [(s, *envelope(np.asarray(t, float), np.asarray(s.y, float))) for s in series]
    tt = np.asarray(t, float)
    tt = tt[np.isfinite(tt)]
    xr = (float(tt.min()), float(tt.max())) if len(tt) else (0.0, 1.0)
    if xr[1] <= xr[0]:
        xr = (xr[0], xr[0] + 1.0)
    yr = _range([y for _, _, y in thinned])
    fr = _Frame(xr, yr, width, height)
    body = fr.axes(xlabel, ylabel)
    for m in markers:
        if xr[0] <= m.x <= xr[1]:
            x = float(fr.px(m.x))
            body.append(
                f'<line x1="{x:.1f}" y1="{MARGIN_T}" x2="{x:.1f}" y2="{MARGIN_T + fr.ph}" stroke="{m.color}" '
                f'stroke-width="1" stroke-dasharray="2 3"><title>{escape(m.text)}</title></line>'
            )
    legend = []
    for k, (s, x, y) in enumerate(thinned):
        color = s.color or PALETTE[k % len(PALETTE)]
        body.append(_polyline(fr, x, y, color, s.dashed))
        legend.append((s.label, color))
    body.extend(_legend(legend, width))
    return _svg(width, height, body, title, kind)


def xy_plot(
    x: np.ndarray,
    y: np.ndarray,
    xlabel: str,
    ylabel: str,
    title: str,
    kind: str,
    points: Sequence[tuple[float, float, str, str]] = (),
    size: int = 420,
) -> str:
    """A path ``(x, y)`` with equal scales on both axes (a ground track), and labelled ``points``
    ``(x, y, label, colour)`` (home, start, end)."""
    xs, ys = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    if len(xs) > 4 * MAX_BUCKETS:  # thin by stride: a track has no spikes worth an envelope
        stride = len(xs) // (4 * MAX_BUCKETS) + 1
        keep = np.zeros(len(xs), bool)
        keep[::stride] = True
        keep[-1] = True
        ok &= keep
    xs, ys = xs[ok], ys[ok]
    allx = np.concatenate([xs, [p[0] for p in points]])
    ally = np.concatenate([ys, [p[1] for p in points]])
    (x0, x1), (y0, y1) = _range([allx], 0.08), _range([ally], 0.08)
    half = max(x1 - x0, y1 - y0, 2.0) / 2  # equal scales, at least 2 m across
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    width = size + MARGIN_L + MARGIN_R
    height = size + MARGIN_T + MARGIN_B
    fr = _Frame((cx - half, cx + half), (cy - half, cy + half), width, height)
    body = fr.axes(xlabel, ylabel)
    body.append(_polyline(fr, xs, ys, PALETTE[0], False))
    for px_, py_, label, color in points:
        X, Y = float(fr.px(px_)), float(fr.py(py_))
        body.append(
            f'<circle cx="{X:.1f}" cy="{Y:.1f}" r="4" fill="{color}"><title>{escape(label)}</title></circle>'
        )
        body.append(f'<text x="{X + 6:.1f}" y="{Y - 6:.1f}">{escape(label)}</text>')
    return _svg(width, height, body, title, kind)


def bar_plot(
    labels: Sequence[str],
    values: Sequence[float],
    ylabel: str,
    title: str,
    kind: str,
    colors: Sequence[str] | None = None,
    width: int = WIDTH,
    height: int = 260,
) -> str:
    """One bar per label (e.g. the energy of each flight phase), its value written above it."""
    vals = np.asarray(values, float)
    hi = float(np.nanmax(vals)) if len(vals) and np.isfinite(vals).any() else 1.0
    lo = min(0.0, float(np.nanmin(vals))) if len(vals) else 0.0
    fr = _Frame((0.0, max(1, len(vals))), (lo, hi * 1.15 if hi > 0 else 1.0), width, height + 40)
    fr.ph = height - MARGIN_T - MARGIN_B  # leave room under the axis for slanted labels
    body = [_area(fr)]
    yt = nice_ticks(fr.y0, fr.y1, 5)
    for v in yt:
        y = float(fr.py(v))
        body.append(f'<line x1="{MARGIN_L}" y1="{y:.1f}" x2="{MARGIN_L + fr.pw}" y2="{y:.1f}" class="grid"/>')
        body.append(f'<text x="{MARGIN_L - 6}" y="{y + 4:.1f}" text-anchor="end">{_fmt_tick(v, yt)}</text>')
    body.append(
        f'<text x="14" y="{MARGIN_T + fr.ph / 2:.0f}" text-anchor="middle" class="label" '
        f'transform="rotate(-90 14 {MARGIN_T + fr.ph / 2:.0f})">{escape(ylabel)}</text>'
    )
    slot = fr.pw / max(1, len(vals))
    bw = min(60.0, slot * 0.7)
    for k, (label, v) in enumerate(zip(labels, vals, strict=True)):
        if not math.isfinite(v):
            continue
        color = (colors[k] if colors else None) or PALETTE[k % len(PALETTE)]
        x = MARGIN_L + slot * (k + 0.5) - bw / 2
        y_top, y_base = float(fr.py(max(v, 0.0))), float(fr.py(min(v, 0.0)))
        body.append(
            f'<rect x="{x:.1f}" y="{y_top:.1f}" width="{bw:.1f}" height="{max(0.5, y_base - y_top):.1f}" '
            f'fill="{color}"><title>{escape(label)}: {v:.4g}</title></rect>'
        )
        body.append(f'<text x="{x + bw / 2:.1f}" y="{y_top - 4:.1f}" text-anchor="middle">{v:.3g}</text>')
        lx, ly = x + bw / 2, MARGIN_T + fr.ph + 12
        body.append(
            f'<text x="{lx:.1f}" y="{ly:.1f}" text-anchor="end" transform="rotate(-30 {lx:.1f} {ly:.1f})">'
            f"{escape(label)}</text>"
        )
    return _svg(width, height + 40, body, title, kind)


def lane_plot(
    t_range: tuple[float, float],
    segments: Sequence[tuple[float, float, str, str]],
    markers: Sequence[Marker],
    title: str,
    kind: str,
    width: int = WIDTH,
) -> str:
    """A timeline: coloured ``segments`` ``(t0, t1, label, colour)`` (flight phases) on one lane and
    event ``markers`` on a second."""
    height = 120
    t0, t1 = t_range
    if t1 <= t0:
        t1 = t0 + 1.0
    fr = _Frame((t0, t1), (0.0, 2.0), width, height)
    body = [_area(fr)]
    xt = nice_ticks(t0, t1, 8)
    for v in xt:
        x = float(fr.px(v))
        body.append(f'<line x1="{x:.1f}" y1="{MARGIN_T}" x2="{x:.1f}" y2="{MARGIN_T + fr.ph}" class="grid"/>')
        body.append(
            f'<text x="{x:.1f}" y="{MARGIN_T + fr.ph + 14}" text-anchor="middle">{_fmt_tick(v, xt)}</text>'
        )
    body.append(
        f'<text x="{MARGIN_L + fr.pw / 2:.0f}" y="{height - 4}" text-anchor="middle" class="label">'
        "simulation time [s]</text>"
    )
    body.append(f'<text x="{MARGIN_L - 6}" y="{float(fr.py(1.5)) + 4:.1f}" text-anchor="end">phase</text>')
    body.append(f'<text x="{MARGIN_L - 6}" y="{float(fr.py(0.5)) + 4:.1f}" text-anchor="end">events</text>')
    ytop, ymid = float(fr.py(1.9)), float(fr.py(1.1))
    for a, b, label, color in segments:
        xa, xb = float(fr.px(max(a, t0))), float(fr.px(min(b, t1)))
        body.append(
            f'<rect x="{xa:.1f}" y="{ytop:.1f}" width="{max(0.5, xb - xa):.1f}" height="{ymid - ytop:.1f}" '
            f'fill="{color}" fill-opacity="0.7"><title>{escape(label)} {a:.1f}-{b:.1f} s</title></rect>'
        )
        if xb - xa > 7 * len(label) + 6:
            body.append(f'<text x="{xa + 4:.1f}" y="{(ytop + ymid) / 2 + 4:.1f}">{escape(label)}</text>')
    y0, y1 = float(fr.py(0.9)), float(fr.py(0.1))
    for m in markers:
        x = float(fr.px(m.x))
        body.append(
            f'<line x1="{x:.1f}" y1="{y0:.1f}" x2="{x:.1f}" y2="{y1:.1f}" stroke="{m.color}" '
            'stroke-width="3">'
            f"<title>{m.x:.2f} s: {escape(m.text)}</title></line>"
        )
    return _svg(width, height, body, title, kind)


def scatter_plot(
    points: Sequence[tuple[float, float, str, str]],
    xlabel: str,
    ylabel: str,
    title: str,
    kind: str,
    width: int = WIDTH,
    height: int = 300,
) -> str:
    """Dots ``(x, y, colour, tooltip)`` (e.g. one per case of a sweep)."""
    xs = np.array([p[0] for p in points], float)
    ys = np.array([p[1] for p in points], float)
    fr = _Frame(_range([xs], 0.06), _range([ys], 0.1), width, height)
    body = fr.axes(xlabel, ylabel)
    for x, y, color, tip in points:
        body.append(
            f'<circle cx="{float(fr.px(x)):.1f}" cy="{float(fr.py(y)):.1f}" r="4" fill="{color}" '
            f'fill-opacity="0.8"><title>{escape(tip)}</title></circle>'
        )
    return _svg(width, height, body, title, kind)
