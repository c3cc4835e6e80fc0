"""JUnit XML reports of flight requirements, so that any CI shows a flight's verdict natively.

One report is one ``<testsuites>`` holding one ``<testsuite>`` with one ``<testcase>`` per
:class:`sitl.requirements.Requirement` (flight time, landing state of charge, minimum voltage, no
crash, ...). A requirement not met gets ``<failure message="REASON" type="RequirementNotMet">``
with the one-line reason and the suite's ``<system-out>`` lists every reason; the suite's
``<properties>`` hold the measured figures, limits and units (``flight_time.measured`` = ``11.2``,
``flight_time.limit`` = ``12.0``, ``flight_time.unit`` = ``min``, ...) plus any caller properties
(scenario, seed, airframe). The format is the common Ant/Jenkins one (``junit-10.xsd`` style:
``testsuite`` with name, tests, failures, errors, skipped, time, timestamp, hostname, id;
``testcase`` with classname, name, time); ``tests/test_junit.py`` validates the output against
the schema in ``tests/data/junit-10.xsd``. Standard library only (``xml.etree``).

Public API
----------
``write_junit(path, suite_name, requirements, duration_s, *, timestamp=None, properties=None,
classname=None, hostname=None) -> pathlib.Path``
    Writes the report (UTF-8, parent directories created) and returns the path.
    ``duration_s`` is the wall time of the whole check [s] (the suite's ``time``); the cases get
    ``time="0.000"`` because the requirements are verdicts on one flight, not separate runs.
    ``timestamp`` is the start of the check (a ``datetime``; default: now minus ``duration_s``),
    written in UTC without a zone suffix as the schema wants. ``properties`` are extra
    name/value pairs for the suite. ``classname`` defaults to ``"sitl." + suite_name`` with
    characters other than letters, digits, ``_`` and ``.`` replaced by ``_``.
``junit_element(...) -> xml.etree.ElementTree.Element`` and ``junit_xml(...) -> str``
    The same report as an element tree or a string (same arguments, no path).

Typical use in a command (``sitl endurance --junit PATH``)::

    from sitl.junit import write_junit
    from sitl.requirements import exit_code_and_line, standard_requirements

    # summary: Simulation.summary(), or EnduranceResult.to_dict() (which needs impact_speed_m_s
    # and battery_cut_off for the "no crash" case; without them that case reads "not measured")
    reqs = standard_requirements(summary, flight_time_min=args.require_flight_time,
                                 landing_soc_pct=args.require_landing_soc)
    if args.junit:
        write_junit(args.junit, f"endurance.{scenario.meta.name}", reqs, wall_s,
                    properties={"scenario": scenario.meta.name, "seed": scenario.meta.seed})
    code, line = exit_code_and_line(reqs)
"""

from __future__ import annotations

import datetime as _dt
import re
import socket
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

from sitl.requirements import Requirement

__all__ = ["FAILURE_TYPE", "junit_element", "junit_xml", "write_junit"]

FAILURE_TYPE = "RequirementNotMet"


def _seconds(x: float) -> str:
    return f"{max(0.0, float(x)):.3f}"


def _timestamp(ts: _dt.datetime | None, duration_s: float) -> str:
    if ts is None:
        ts = _dt.datetime.now(_dt.UTC) - _dt.timedelta(seconds=max(0.0, duration_s))
    elif ts.tzinfo is not None:
        ts = ts.astimezone(_dt.UTC)
    return ts.strftime("%Y-%m-%dT%H:%M:%S")


def _number(x: float | None) -> str:
    if x is None:
        return ""
    return repr(float(x))


def _failure_text(r: Requirement) -> str:
    lines = [r.reason, f"measured: {r.measured_text()}"]
    if r.limit is not None:
        lines.append(f"required: {r.limit_text()}")
    if r.margin is not None:
        lines.append(f"margin: {r.margin:+.{r.precision}f} {r.unit}".rstrip())
    return "\n".join(lines)


def junit_element(
    suite_name: str,
    requirements: Iterable[Requirement],
    duration_s: float,
    *,
    timestamp: _dt.datetime | None = None,
    properties: Mapping[str, object] | None = None,
    classname: str | None = None,
    hostname: str | None = None,
) -> ET.Element:
    """The report as an element tree (root ``<testsuites>``); see the module docstring."""
    reqs = list(requirements)
    failures = sum(1 for r in reqs if not r.met)
    stamp = _timestamp(timestamp, duration_s)
    total = _seconds(duration_s)
    cls = classname or "sitl." + re.sub(r"[^A-Za-z0-9_.]", "_", suite_name)
    counts = {"tests": str(len(reqs)), "failures": str(failures), "errors": "0", "skipped": "0"}

    root = ET.Element("testsuites", {"name": suite_name, **counts, "time": total, "timestamp": stamp})
    suite = ET.SubElement(
        root,
        "testsuite",
        {
            "name": suite_name,
            **counts,
            "time": total,
            "timestamp": stamp,
            "hostname": hostname or socket.gethostname() or "localhost",
            "id": "0",
            "package": cls,
        },
    )
    props = ET.SubElement(suite, "properties")
    for key, value in (properties or {}).items():
        ET.SubElement(props, "property", {"name": str(key), "value": str(value)})
    for r in reqs:
        ET.SubElement(props, "property", {"name": f"{r.name}.measured", "value": _number(r.measured)})
        ET.SubElement(props, "property", {"name": f"{r.name}.limit", "value": _number(r.limit)})
        ET.SubElement(props, "property", {"name": f"{r.name}.unit", "value": r.unit})
        ET.SubElement(props, "property", {"name": f"{r.name}.met", "value": "true" if r.met else "false"})
    for r in reqs:
        case = ET.SubElement(suite, "testcase", {"classname": cls, "name": r.name, "time": "0.000"})
        if not r.met:
            failure = ET.SubElement(case, "failure", {"message": r.reason, "type": FAILURE_TYPE})
            failure.text = _failure_text(r)
        # no <system-out> inside a testcase: the strict Ant schema refuses it (the suite has it)
    ET.SubElement(suite, "system-out").text = "\n".join(r.reason for r in reqs)
    ET.SubElement(suite, "system-err").text = ""
    return root


def junit_xml(
    suite_name: str,
    requirements: Iterable[Requirement],
    duration_s: float,
    *,
    timestamp: _dt.datetime | None = None,
    properties: Mapping[str, object] | None = None,
    classname: str | None = None,
    hostname: str | None = None,
) -> str:
    """The report as an XML document string (with the XML declaration)."""
    root = junit_element(
        suite_name,
        requirements,
        duration_s,
        timestamp=timestamp,
        properties=properties,
        classname=classname,
        hostname=hostname,
    )
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_junit(
    path: str | Path,
    suite_name: str,
    requirements: Iterable[Requirement],
    duration_s: float,
    *,
    timestamp: _dt.datetime | None = None,
    properties: Mapping[str, object] | None = None,
    classname: str | None = None,
    hostname: str | None = None,
) -> Path:
    """Write the report to ``path`` (UTF-8, parents created) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = junit_xml(
        suite_name,
        requirements,
        duration_s,
        timestamp=timestamp,
        properties=properties,
        classname=classname,
        hostname=hostname,
    )
    out.write_text(text, encoding="utf-8")
    return out
