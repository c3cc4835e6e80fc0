"""``sitl fly FILE``: fly a mission file headless, as fast as possible, and print the flight summary.

``--tlog PATH`` records every MAVLink frame in and out of the endpoint; without ``--mavlink`` the
endpoint runs without links, so the tlog holds what the vehicle would have sent (heartbeats,
streams, STATUSTEXT events).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from bridges.mavlink.cli import add_fly_arguments
from sitl.cli.browser import ReportLog, add_report_argument, command_line, write_run_report
from sitl.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    add_requirement_arguments,
    add_scenario_arguments,
    format_summary,
    report_requirements,
    requirement_limits,
    run_json,
    write_json,
)

FLY_DURATION_S = 1800.0


def register(sub: Any) -> None:
    """Add ``sitl fly`` to the subcommands."""
    fly = sub.add_parser(
        "fly", help="fly a mission file (QGC .plan / QGC WPL 110) headless, print the summary"
    )
    fly.add_argument("file", help="mission file")
    fly.add_argument(
        "--scenario", default="hover", help="bundled scenario or .toml (vehicle starts on the ground)"
    )
    fly.add_argument("--seed", type=int, help="override scenario.seed")
    fly.add_argument("--duration", type=float, help="time limit [s] (default 1800)")
    add_fly_arguments(fly)
    fly.add_argument("--tlog", metavar="PATH", help="MAVLink telemetry log of every frame in and out")
    fly.add_argument("--log", metavar="PATH", help="columnar log (.csv, or .parquet with pyarrow)")
    fly.add_argument("--json", metavar="PATH", help="write the summary as JSON (flight time, landing SoC)")
    add_scenario_arguments(fly)
    add_requirement_arguments(fly)
    add_report_argument(fly)
    fly.set_defaults(func=cmd_fly)


def cmd_fly(args: argparse.Namespace) -> int:
    """``sitl fly FILE``: the mission flown headless, as fast as possible, then the flight summary."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for
    from bridges.mavlink.cli import mission_items, signing_key
    from bridges.mavlink.mission_files import MissionFileError
    from bridges.mavlink.signing import SigningKeyError
    from sitl.cli.run import close_tlog, served_scenario
    from sitl.served import fly
    from sitl.simulation import Simulation

    scenario = served_scenario(args, args.duration or FLY_DURATION_S)
    try:
        items = mission_items(args.file, scenario)  # checked against the scenario's MIS_DIST_1WP
        key = signing_key(args)
    except (MissionFileError, SigningKeyError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not items:
        print(f"sitl: {args.file}: the mission is empty", file=sys.stderr)
        return EXIT_BAD_INPUT
    sim = Simulation(scenario)
    ap = autopilot_for(sim)
    urls = list(args.mavlink or [])
    backend = MavlinkAutopilotBackend(
        ap, urls=urls or [], mission_items=items, auto_start=True, serve=bool(urls) or bool(args.tlog)
    )
    backend.sim = sim
    if key is not None:
        backend.endpoint.set_signing_key(key)
    tlog = None
    if args.tlog:
        from bridges.logs.tlog import TlogWriter

        tlog = backend.endpoint.tlog = TlogWriter(args.tlog)
    report_log = ReportLog(getattr(args, "report", None), getattr(args, "log", None))
    try:
        result = fly(scenario, backend, None, True, stop_when_done=True, log_path=report_log.path)
    finally:
        close_tlog(tlog)
    events = [[t * 1e-6, sev, text] for t, sev, text in backend.events]
    doc = run_json(scenario, result, mission=str(args.file), events=events)
    if getattr(args, "json", None):
        write_json(args.json, doc)
    if getattr(args, "log", None) is None:
        result.log_path = None  # the report's temporary log is no output of the run
    print(format_summary(scenario, result))
    for t_us, _sev, text in backend.events:
        print(f"event         {t_us * 1e-6:8.2f} s  {text}")
    from sitl.requirements import annotate_unmet, standard_requirements

    reqs = standard_requirements(result.summary, **requirement_limits(args))
    reqs = annotate_unmet(reqs, str(result.summary.get("flight_end", "")))
    try:
        write_run_report(args.report, doc, report_log.path, command_line(args), reqs, events)
    finally:
        report_log.cleanup()
    if result.interrupted:
        return EXIT_INTERRUPTED
    return report_requirements(args, "fly", scenario, reqs, result.wall_s)
