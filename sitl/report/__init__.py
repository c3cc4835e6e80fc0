"""The HTML flight report (``--report FILE.html``): one self-contained file for CI artifacts.

``write_report(path, summary=..., log_path=...)`` reads the columnar log and its events sidecar
(:mod:`sitl.report.flight`), judges the requirements (:mod:`sitl.requirements`) and writes the page
(:mod:`sitl.report.html`, plots in :mod:`sitl.report.svg`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sitl.report.flight import Event, load_flight, merge_events
from sitl.report.html import build_report
from sitl.requirements import Requirement, standard_requirements

__all__ = ["Event", "build_report", "write_report"]


def write_report(
    path: str | Path,
    *,
    summary: Mapping[str, Any],
    requirements: Sequence[Requirement] | None = None,
    log_path: str | Path | None = None,
    events: Sequence[Event] | Sequence[tuple[float, int, str]] = (),
    title: str = "",
    command: str = "",
    generated: str | None = None,
) -> Path:
    """Write the report of one flight to ``path`` (parents created); returns the path.

    ``summary``: the run's JSON summary (``sitl run --json`` / ``sitl endurance --json`` keys).
    ``requirements``: the verdicts to show (default: :func:`standard_requirements` of the
    summary, reported but not gated except the no-crash limit). ``log_path``: the columnar log
    (its ``<stem>.events.csv`` is read too); ``None`` gives a report without plots. ``events``:
    more events (e.g. the endurance result's), merged with the log's.
    """
    log = None
    log_events: list[Event] = []
    if log_path is not None and Path(log_path).is_file():
        log, log_events = load_flight(log_path)
    reqs = list(requirements) if requirements is not None else standard_requirements(summary)
    page = build_report(
        summary=summary,
        requirements=reqs,
        log=log,
        events=merge_events(log_events, list(events)),
        title=title,
        command=command,
        generated=generated,
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return out
