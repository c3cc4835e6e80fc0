"""The HTML report of a sweep (``sitl sweep --report FILE.html``): every case's verdict in one file.

Top to bottom: the verdict banner (how many cases passed, failed a requirement, raised), the
requirements the cases were judged by, a scatter of flight time against the sweep's ``x`` field
(pass green, fail red; inline SVG), the sweep's own figures (the PNGs of ``sitl.sweep.plots``,
inlined as base64 so the file stands alone), and the case table: the varied fields, PASS / FAIL /
ERROR in colour, each gated requirement's margin, the figures, and the reason a case failed.

Reads only the table rows (``sitl.sweep.store`` columns: ``case_index``, ``case_id``, the
fields, ``status``, ``pass``, ``unmet``, ``error``, ``req.<name>``, ``req.<name>.margin``,
``flight_time_s``, ...), so it works on a sweep resumed or re-judged from its journal.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

from sitl.report.html import CSS, FAIL_COLOR, PASS_COLOR
from sitl.report.svg import scatter_plot

UNITS = {"flight_time": "min", "landing_soc": "%", "min_voltage": "V", "no_crash": "m/s"}
LIMIT_WORDS = {
    "flight_time_min": ("flight time", ">=", "min"),
    "landing_soc_pct": ("landing state of charge", ">=", "%"),
    "min_voltage_v": ("minimum voltage", ">=", "V"),
    "max_impact_m_s": ("touchdown speed", "<=", "m/s"),
}
_BADGE = {"pass": "pass", "fail": "fail", "error": "fail"}
SWEEP_CSS = """
td.pass{background:#dafbe1}td.fail{background:#ffebe9}td.error{background:#fff8c5}
img.figure{max-width:100%;border:1px solid #d0d7de;border-radius:6px;background:#fff;margin:4px 0}
"""


def case_verdict(row: Mapping[str, Any]) -> str:
    """``pass``, ``fail`` (a requirement not met) or ``error`` (the case raised)."""
    if row.get("status") != "ok":
        return "error"
    return "pass" if row.get("pass") else "fail"


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.4g}"
    return escape(str(v))


def _scatter(rows: Sequence[Mapping[str, Any]], x_field: str | None) -> str:
    """Flight time [min] against ``x_field`` (the case index without one), coloured by verdict."""
    pts = []
    for r in rows:
        y = _num(r.get("flight_time_min", _num(r.get("flight_time_s")) / 60.0))
        x = _num(r.get(x_field)) if x_field else _num(r.get("case_index"))
        if math.isfinite(x) and math.isfinite(y):
            pts.append((x, y, case_verdict(r), str(r.get("case_id", ""))))
    if not pts:
        return '<p class="none">No case with a flight time to plot.</p>'
    dots = [
        (x, y, PASS_COLOR if v == "pass" else FAIL_COLOR, f"{cid}: {y:.2f} min ({v})") for x, y, v, cid in pts
    ]
    return scatter_plot(
        dots, x_field or "case", "flight time [min]", "flight time per case", "sweep_flight_time"
    )


def _figure_img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img class="figure" alt="{escape(path.name)}" src="data:image/png;base64,{data}">'


def build_sweep_report(
    *,
    name: str,
    rows: Sequence[Mapping[str, Any]],
    fields: Sequence[str],
    requirements: Mapping[str, float | None],
    figures: Sequence[str | Path] = (),
    x_field: str | None = None,
    command: str = "",
    generated: str | None = None,
) -> str:
    """The sweep report page (see the module docstring) as a string."""
    n = len(rows)
    verdicts = [case_verdict(r) for r in rows]
    n_pass, n_fail, n_err = (verdicts.count(v) for v in ("pass", "fail", "error"))
    if n and n_pass == n:
        cls, text = "pass", f"PASS: all {n} cases met their requirements"
    elif n:
        cls, text = (
            "fail",
            f"FAIL: {n_fail + n_err} of {n} cases ({n_fail} failed a requirement, {n_err} raised)",
        )
    else:
        cls, text = "info", "no case has a result yet"
    when = generated or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    gated = [(k, v) for k, v in requirements.items() if v is not None]
    req_items = "".join(
        f"<li>{escape(LIMIT_WORDS.get(k, (k, '', ''))[0])} {escape(LIMIT_WORDS.get(k, ('', '>=', ''))[1])} "
        f"{v:g} {escape(LIMIT_WORDS.get(k, ('', '', ''))[2])}</li>"
        for k, v in gated
    )
    req_names = sorted(
        {k.split(".")[1] for r in rows for k in r if k.startswith("req.") and k.count(".") == 1}
    )
    head = (
        "<tr><th>case</th><th>id</th>"
        + "".join(f"<th>{escape(f)}</th>" for f in fields)
        + "<th>verdict</th>"
        + "".join(f"<th>{escape(q)} margin [{UNITS.get(q, '')}]</th>" for q in req_names)
        + "<th>flight time [min]</th><th>min voltage [V]</th><th>end</th><th>reason</th></tr>"
    )
    body_rows = []
    for r, v in zip(rows, verdicts, strict=True):
        reason = r.get("unmet") or r.get("error") or ""
        margins = "".join(f'<td class="num">{_cell(r.get(f"req.{q}.margin"))}</td>' for q in req_names)
        ft = r.get("flight_time_min", _num(r.get("flight_time_s")) / 60.0)
        body_rows.append(
            f'<tr data-case="{escape(str(r.get("case_id", "")))}" data-verdict="{v}">'
            f'<td class="num">{_cell(r.get("case_index"))}</td><td>{_cell(r.get("case_id"))}</td>'
            + "".join(f'<td class="num">{_cell(r.get(f))}</td>' for f in fields)
            + f'<td class="{v}"><span class="verdict {_BADGE[v]}">{v.upper()}</span></td>'
            + margins
            + f'<td class="num">{_cell(ft)}</td><td class="num">{_cell(r.get("min_voltage_v"))}</td>'
            f"<td>{_cell(r.get('end_reason'))}</td><td>{escape(str(reason))}</td></tr>"
        )
    figs = "".join(_figure_img(Path(p)) for p in figures if Path(p).is_file())
    summary = {"sweep": name, "cases": n, "pass": n_pass, "fail": n_fail, "error": n_err,
               "requirements": dict(requirements)}  # fmt: skip
    parts = [
        f"<h1>Sweep report: {escape(name)}</h1><div class=meta>{escape(command)} · generated {when}</div>",
        "<h2>Verdict</h2>",
        f'<div class="banner {cls}" id="verdict" data-verdict="{cls}">{escape(text)}</div>',
        "<p>Requirements: " + (f"<ul>{req_items}</ul>" if req_items else "none gated") + "</p>",
        "<h2>Flight time per case</h2>",
        _scatter(rows, x_field),
        "<h2>Figures</h2>" + (figs or '<p class="none">No figures.</p>'),
        "<h2>Cases</h2>",
        '<div style="overflow-x:auto"><table id="cases">' + head + "".join(body_rows) + "</table></div>",
    ]
    return (
        "<!doctype html>\n<html lang=en><head><meta charset=utf-8>"
        f"<title>Sweep report: {escape(name)}</title><style>{CSS}{SWEEP_CSS}</style>"
        '<script type="application/json" id="sitl-summary">'
        + json.dumps(summary, sort_keys=True, default=str).replace("</", "<\\/")
        + "</script></head><body><main>"
        + "".join(parts)
        + "</main></body></html>\n"
    )


def write_sweep_report(path: str | Path, **kwargs: Any) -> Path:
    """Write :func:`build_sweep_report` to ``path`` (parents created); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_sweep_report(**kwargs), encoding="utf-8")
    return out
