"""The HTML flight report: one self-contained file (inline CSS and SVG, no JavaScript, no network).

Top to bottom: the verdict banner and the requirement table (pass / fail in colour, the margin in
the requirement's unit, the one-line reason of :mod:`sitl.requirements`), the summary figures,
then the plots (altitude with its set-point, ground track, battery voltage / current / state of
charge, per-motor current and speed, battery / motor / ESC temperatures when the log has them,
energy per phase, the phase and events timeline) and the events table. The summary is also
embedded verbatim as JSON (``<script type="application/json" id="sitl-summary">``) so a tool can
read the figures back from the file.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from html import escape
from typing import Any

import numpy as np

from sitl.report.flight import Event, Phase, phases
from sitl.report.svg import PALETTE, Marker, Series, bar_plot, lane_plot, time_plot, xy_plot
from sitl.requirements import Requirement, exit_code_and_line

PASS_COLOR, FAIL_COLOR, INFO_COLOR = "#1a7f37", "#cf222e", "#6e7781"

# (summary key, label, unit, scale, decimals): the figures shown under the verdicts, when present
FIGURES: tuple[tuple[str, str, str, float, int], ...] = (
    ("end_reason", "how the flight ended", "", 1.0, 0),
    ("flight_end", "how the flight ended", "", 1.0, 0),
    ("sim_time_s", "simulated time", "s", 1.0, 1),
    ("flight_time_s", "flight time", "min", 1 / 60, 2),
    ("energy_battery_j", "battery energy", "kJ", 1e-3, 2),
    ("energy_motors_j", "motor energy", "kJ", 1e-3, 2),
    ("min_bus_voltage_v", "minimum bus voltage", "V", 1.0, 3),
    ("min_voltage_v", "minimum bus voltage", "V", 1.0, 3),
    ("final_soc", "final state of charge", "%", 100.0, 2),
    ("soc_at_touchdown", "state of charge at touchdown", "%", 100.0, 2),
    ("landing_soc", "state of charge at landing", "%", 100.0, 2),
    ("max_altitude_m", "maximum altitude", "m", 1.0, 2),
    ("impact_speed_m_s", "touchdown speed", "m/s", 1.0, 2),
    ("battery_cut_off", "battery cut-off", "", 1.0, 0),
    ("real_time_factor", "real-time factor", "x", 1.0, 1),
)

CSS = """
body{font:14px/1.4 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1f2328;
 background:#f6f8fa}
main{max-width:1000px;margin:0 auto;padding:16px 20px 40px}
h1{font-size:22px;margin:8px 0 4px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #d0d7de}
.meta{color:#57606a;font-size:13px}
.banner{padding:12px 16px;border-radius:6px;color:#fff;font-size:17px;font-weight:600;margin:14px 0}
.banner.pass{background:#1a7f37}.banner.fail{background:#cf222e}.banner.info{background:#6e7781}
table{border-collapse:collapse;width:100%;background:#fff}
th,td{border:1px solid #d0d7de;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#eaeef2;font-weight:600}td.num{text-align:right;font-variant-numeric:tabular-nums}
.verdict{font-weight:700;color:#fff;text-align:center;border-radius:3px;padding:1px 6px}
.verdict.pass{background:#1a7f37}.verdict.fail{background:#cf222e}.verdict.info{background:#6e7781}
.figures{display:grid;grid-template-columns:repeat(auto-fill,minmax(220px,1fr));gap:6px}
.figure{background:#fff;border:1px solid #d0d7de;border-radius:6px;padding:6px 10px}
.figure .k{color:#57606a;font-size:12px}.figure .v{font-size:16px;font-weight:600}
svg.plot{background:#fff;border:1px solid #d0d7de;border-radius:6px;margin:4px 0;display:block}
svg.plot text{font-size:11px;fill:#1f2328}svg.plot text.label{font-size:12px;fill:#57606a}
svg.plot .grid{stroke:#eaeef2;stroke-width:1}
.row{display:flex;gap:12px;align-items:flex-start;flex-wrap:wrap}
.sev0,.sev1,.sev2{color:#cf222e;font-weight:600}.sev3{color:#bc4c00;font-weight:600}.sev4{color:#9a6700}
details pre{background:#fff;border:1px solid #d0d7de;padding:8px;overflow:auto;font-size:12px}
.none{color:#57606a;font-style:italic}
"""

SEVERITY_NAMES = ("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug")
PHASE_COLORS = {
    "disarmed": "#afb8c1",
    "on ground": "#afb8c1",
    "in air": "#54aeff",
}


def severity_color(severity: int) -> str:
    """Marker colour of an event: red for emergency..error, orange for warnings, blue otherwise."""
    if severity <= 3:
        return FAIL_COLOR
    if severity == 4:
        return "#d4a72c"
    return "#0969da"


def _phase_color(name: str, k: int) -> str:
    return PHASE_COLORS.get(name) or PALETTE[k % len(PALETTE)]


def _fmt(v: float, decimals: int) -> str:
    return f"{v:.{decimals}f}"


def verdict_class(req: Requirement) -> str:
    """``pass``, ``fail`` or ``info`` (reported only: no limit was asked for)."""
    if not req.met:
        return "fail"
    return "pass" if req.gated else "info"


def verdict_word(req: Requirement) -> str:
    """What the verdict cell says: PASS, FAIL or REPORTED."""
    return {"pass": "PASS", "fail": "FAIL", "info": "REPORTED"}[verdict_class(req)]


def margin_text(req: Requirement) -> str:
    """By how much the figure is inside (+) or outside (-) its limit, in its unit ("" when none)."""
    m = req.margin
    if m is None:
        return ""
    unit = f" {req.unit}" if req.unit else ""
    return f"{'+' if m >= 0 else '-'}{abs(m):.{req.precision}f}{unit}"


def _requirements_html(reqs: Sequence[Requirement]) -> str:
    code, line = exit_code_and_line(reqs)
    gated = any(r.gated for r in reqs)
    cls = "fail" if code else ("pass" if gated else "info")
    word = "FAIL" if code else ("PASS" if gated else "NO REQUIREMENT GATED")
    rows = []
    for r in reqs:
        c = verdict_class(r)
        rows.append(
            f'<tr data-requirement="{escape(r.name)}" data-met="{str(r.met).lower()}">'
            f"<td>{escape(r.description)}</td>"
            f'<td class="num">{escape(r.measured_text())}</td>'
            f'<td class="num">{escape(r.limit_text()) or "-"}</td>'
            f'<td><span class="verdict {c}">{verdict_word(r)}</span></td>'
            f'<td class="num">{escape(margin_text(r))}</td>'
            f'<td class="reason">{escape(r.reason)}</td></tr>'
        )
    return (
        f'<div class="banner {cls}" id="verdict" data-verdict="{cls}">{word}: {escape(line)}</div>'
        '<table id="requirements"><tr><th>requirement</th><th>measured</th><th>limit</th><th>verdict</th>'
        "<th>margin</th><th>reason</th></tr>" + "".join(rows) + "</table>"
    )


def _figures_html(summary: Mapping[str, Any]) -> str:
    cells = []
    seen_labels: set[str] = set()
    for key, label, unit, scale, dec in FIGURES:
        if key not in summary or label in seen_labels:
            continue
        v = summary[key]
        if isinstance(v, bool):
            text = "yes" if v else "no"
        elif isinstance(v, int | float):
            if not math.isfinite(float(v)):
                continue
            text = f"{_fmt(float(v) * scale, dec)} {unit}".strip()
        elif v is None:
            text = "none"
        else:
            text = str(v)
        seen_labels.add(label)
        cells.append(
            f'<div class="figure" data-key="{escape(key)}"><div class="k">{escape(label)}</div>'
            f'<div class="v">{escape(text)}</div></div>'
        )
    return '<div class="figures">' + "".join(cells) + "</div>"


def _col(log: Mapping[str, np.ndarray], name: str) -> np.ndarray | None:
    v = log.get(name)
    return None if v is None else np.asarray(v, float)


def _plots_html(
    log: Mapping[str, np.ndarray], events: Sequence[Event], flight_phases: Sequence[Phase]
) -> str:
    t = _col(log, "time_s")
    if t is None or len(t) < 2:
        return '<p class="none">No log samples to plot.</p>'
    markers = [Marker(e.time_s, e.text, severity_color(e.severity)) for e in events]
    parts: list[str] = ["<h2>Altitude and track</h2>"]
    alt = [Series("altitude [m]", -_col(log, "z_m"))]  # type: ignore[operator]
    sp_z = _col(log, "setpoint_z_m")
    if sp_z is not None and np.isfinite(sp_z).any():
        alt.append(Series("altitude set-point [m]", -sp_z, PALETTE[3], dashed=True))
    parts.append(time_plot(t, alt, "altitude [m]", "altitude", "altitude", markers))
    x, y = _col(log, "x_m"), _col(log, "y_m")
    pts = [(0.0, 0.0, "home", "#cf222e"), (float(y[0]), float(x[0]), "start", "#2da44e")]  # type: ignore[index]
    pts.append((float(y[-1]), float(x[-1]), "end", "#0969da"))  # type: ignore[index]
    parts.append('<div class="row">')
    parts.append(xy_plot(y, x, "east [m]", "north [m]", "ground track (north up)", "track", pts))  # type: ignore[arg-type]
    parts.append("</div>")

    parts.append("<h2>Battery</h2>")
    volts = [Series("terminal [V]", _col(log, "bus_voltage_v"))]  # type: ignore[arg-type]
    if "battery_ocv_v" in log:
        volts.append(Series("open circuit [V]", _col(log, "battery_ocv_v"), dashed=True))  # type: ignore[arg-type]
    parts.append(time_plot(t, volts, "voltage [V]", "battery voltage", "battery_voltage", markers))
    parts.append(
        time_plot(
            t,
            [Series("current [A]", _col(log, "battery_current_a"))],  # type: ignore[arg-type]
            "current [A]",
            "battery current",
            "battery_current",
            markers,
        )  # fmt: skip
    )
    parts.append(
        time_plot(
            t,
            [Series("state of charge [%]", 100.0 * _col(log, "battery_soc"))],  # type: ignore[operator]
            "state of charge [%]",
            "battery state of charge",
            "battery_soc",
            markers,
        )  # fmt: skip
    )
    if "battery_temperature_c" in log:
        series = [Series("battery [°C]", _col(log, "battery_temperature_c"))]  # type: ignore[arg-type]
        parts.append(
            time_plot(t, series, "temperature [°C]", "battery temperature", "battery_temperature", markers)
        )
    parts.append("<h2>Motors</h2>")
    for stem, unit, label, kind in (
        ("motor_current_{k}_a", "A", "motor current", "motor_current"),
        ("rotor_speed_{k}_rad_s", "rad/s", "rotor speed", "motor_speed"),
        ("motor_temperature_{k}_c", "°C", "motor winding temperature", "motor_temperature"),
        ("esc_temperature_{k}_c", "°C", "ESC temperature", "esc_temperature"),
    ):
        series = [
            Series(f"motor {k} [{unit}]", _col(log, stem.format(k=k)))  # type: ignore[arg-type]
            for k in range(4)
            if stem.format(k=k) in log
        ]
        if series:
            parts.append(time_plot(t, series, f"{label} [{unit}]", label, kind, markers))

    parts.append("<h2>Energy per phase</h2>")
    parts.append(_phases_html(flight_phases))
    parts.append("<h2>Timeline</h2>")
    segs = [(p.t0_s, p.t1_s, p.name, _phase_color(p.name, k)) for k, p in enumerate(flight_phases)]
    parts.append(lane_plot((float(t[0]), float(t[-1])), segs, markers, "phases and events", "timeline"))
    return "".join(parts)


def _phases_html(flight_phases: Sequence[Phase]) -> str:
    if not flight_phases:
        return '<p class="none">No phases (empty log).</p>'
    labels = [f"{p.name} {p.t0_s:.0f}-{p.t1_s:.0f} s" for p in flight_phases]
    colors = [_phase_color(p.name, k) for k, p in enumerate(flight_phases)]
    bars = bar_plot(
        labels, [p.energy_battery_j / 1000.0 for p in flight_phases], "battery energy [kJ]",
        "battery energy per phase", "energy_per_phase", colors,
    )  # fmt: skip
    rows = "".join(
        f"<tr><td>{escape(p.name)}</td><td class=num>{p.t0_s:.1f}</td><td class=num>{p.t1_s:.1f}</td>"
        f"<td class=num>{p.duration_s:.1f}</td><td class=num>{p.energy_battery_j / 1000:.3f}</td>"
        f"<td class=num>{p.energy_motors_j / 1000:.3f}</td>"
        f"<td class=num>{'' if math.isnan(p.mean_power_w) else f'{p.mean_power_w:.1f}'}</td></tr>"
        for p in flight_phases
    )
    table = (
        '<table id="phases"><tr><th>phase</th><th>from [s]</th><th>to [s]</th><th>duration [s]</th>'
        "<th>battery [kJ]</th><th>motors [kJ]</th><th>mean battery power [W]</th></tr>" + rows + "</table>"
    )
    return bars + table


def _events_html(events: Sequence[Event]) -> str:
    if not events:
        return '<p class="none">No events were logged.</p>'
    rows = "".join(
        f'<tr class="sev{e.severity}"><td class=num>{e.time_s:.2f}</td>'
        f"<td>{SEVERITY_NAMES[e.severity] if 0 <= e.severity < 8 else e.severity}</td>"
        f"<td>{escape(e.text)}</td></tr>"
        for e in events
    )
    return '<table id="events"><tr><th>time [s]</th><th>severity</th><th>event</th></tr>' + rows + "</table>"


def _json_script(doc: Mapping[str, Any]) -> str:
    text = json.dumps(doc, indent=1, sort_keys=True, default=str)
    return text.replace("</", "<\\/")  # a "</script>" in an event text must not end the element


def build_report(
    *,
    summary: Mapping[str, Any],
    requirements: Sequence[Requirement],
    log: Mapping[str, np.ndarray] | None = None,
    events: Sequence[Event] = (),
    title: str = "",
    command: str = "",
    generated: str | None = None,
) -> str:
    """The report page as a string (see the module docstring). ``generated``: the time stamp
    written in the header (default: now, UTC); pass one for a byte-identical file."""
    name = summary.get("scenario", "")
    seed = summary.get("seed")
    heading = title or f"Flight report: {name}" + (f" (seed {seed})" if seed is not None else "")
    when = generated or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    meta = " · ".join(
        escape(str(x))
        for x in (
            command and f"{command}",
            summary.get("airframe") and f"airframe {summary['airframe']}",
            f"generated {when}",
        )
        if x
    )
    flight_phases = phases(dict(log)) if log is not None else []
    body = [
        f"<h1>{escape(heading)}</h1><div class=meta>{meta}</div>",
        "<h2>Requirements</h2>",
        _requirements_html(requirements),
        "<h2>Summary</h2>",
        _figures_html(summary),
        _plots_html(log, events, flight_phases)
        if log is not None
        else '<p class="none">No log: no plots.</p>',
        "<h2>Events</h2>",
        _events_html(events),
        "<h2>Raw summary</h2><details><summary>summary JSON</summary><pre>"
        + escape(json.dumps(summary, indent=2, sort_keys=True, default=str))
        + "</pre></details>",
    ]
    return (
        "<!doctype html>\n<html lang=en><head><meta charset=utf-8>"
        '<meta name=viewport content="width=device-width, initial-scale=1">'
        f"<title>{escape(heading)}</title><style>{CSS}</style>"
        f'<script type="application/json" id="sitl-summary">{_json_script(summary)}</script>'
        "</head><body><main>" + "".join(body) + "</main></body></html>\n"
    )
