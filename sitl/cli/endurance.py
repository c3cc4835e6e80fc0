"""``sitl endurance [SCENARIO]``: fly until the battery failsafe lands the vehicle, then report."""

from __future__ import annotations

import argparse
from typing import Any

from sitl.cli.browser import ReportLog, add_report_argument, command_line, write_run_report
from sitl.cli.common import (
    add_requirement_arguments,
    add_scenario_arguments,
    report_requirements,
    requirement_limits,
    scenario_overrides,
)
from sitl.cli.taps import add_telemetry_arguments, close_tlog, open_tlog, print_tap_lines, telemetry_taps
from sitl.scenario import load_scenario


def register(sub: Any) -> None:
    """Add ``sitl endurance`` to the subcommands."""
    endu = sub.add_parser("endurance", help="fly until the battery failsafe lands the vehicle; report")
    endu.add_argument("scenario", nargs="?", default="endurance", help="scenario (default: endurance)")
    endu.add_argument("--seed", type=int, help="override scenario.seed")
    endu.add_argument("--duration", type=float, help="cap on the simulated time [s]")
    endu.add_argument("--json", metavar="PATH", help="write the report as JSON")
    endu.add_argument("--log", metavar="PATH", help="columnar log (.csv, or .parquet with pyarrow)")
    add_scenario_arguments(endu)
    add_requirement_arguments(endu)
    add_telemetry_arguments(endu)
    add_report_argument(endu)
    endu.set_defaults(func=cmd_endurance)


def cmd_endurance(args: argparse.Namespace) -> int:
    """Fly the endurance flight, print the report, check the requirements (exit 1 when unmet)."""
    from sitl.endurance import format_report, requirements, run_endurance
    from sitl.endurance import write_json as write_endurance_json

    scenario = load_scenario(args.scenario, scenario_overrides(args))
    taps = telemetry_taps(args)
    report_log = ReportLog(getattr(args, "report", None), getattr(args, "log", None))
    tlog = open_tlog(args)
    try:
        try:
            result = run_endurance(scenario, log_path=report_log.path, taps=taps, tlog=tlog)
        finally:
            close_tlog(tlog)
        print(format_report(result))
        if args.log:
            print(f"log           {args.log}")
        print_tap_lines(taps)
        if args.json:
            write_endurance_json(result, args.json)
        reqs = requirements(result, **requirement_limits(args))
        summary = {**result.to_dict(), "airframe": scenario.meta.airframe}
        write_run_report(args.report, summary, report_log.path, command_line(args), reqs, result.events)
    finally:
        report_log.cleanup()
    return report_requirements(args, "endurance", scenario, reqs, result.wall_s)
