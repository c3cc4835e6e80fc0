"""``sitl run [SCENARIO]``: fly a scenario (served over MAVLink, or headless) and print its summary."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from bridges.mavlink.cli import add_run_arguments as add_mavlink_arguments
from bridges.px4.cli import add_px4_arguments
from sitl.cli.browser import ReportLog, command_line, linger, start_web, web_live_url, write_run_report
from sitl.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    add_requirement_arguments,
    add_scenario_arguments,
    format_summary,
    report_requirements,
    requirement_limits,
    requirements_asked,
    run_json,
    scenario_overrides,
    write_json,
)
from sitl.cli.taps import (
    TapError,
    add_telemetry_arguments,
    attach_mavlink,
    close_tlog,
    open_tlog,
    print_tap_lines,
    telemetry_taps,
    vehicle_path,
)
from sitl.scenario import load_scenario

# `sitl run` (also --serve / --mission) without a scenario: the default vehicle served on the ground
# at home, disarmed, waiting for its ground station or MAVSDK script (as PX4 SITL does)
DEFAULT_GROUND_SCENARIO = "hover"
# `--no-serve` / `--autopilot px4` without a scenario: `hold` (the embedded autopilot takes off and
# holds 5 m; PX4 ignores its [autopilot] script: on the ground at home)
DEFAULT_SCENARIO = "hold"
SERVE_FOREVER_S = 86400.0  # a served run without --duration runs until Ctrl-C (the longest duration)


def register(sub: Any) -> None:
    """Add ``sitl run`` to the subcommands."""
    run = sub.add_parser("run", help="run a scenario and print the flight summary")
    run.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="bundled scenario name or path to a .toml (default: the vehicle on the ground at home, "
        f"served until Ctrl-C; with --no-serve or --autopilot px4: {DEFAULT_SCENARIO})",
    )
    run.add_argument("--seed", type=int, help="override scenario.seed")
    run.add_argument("--duration", type=float, help="override scenario.duration_s [s]")
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--realtime", action="store_true", help="pace the simulation at real time")
    pace.add_argument("--speedup", type=float, metavar="N", help="pace the simulation at N x real time")
    run.add_argument("--log", metavar="PATH", help="columnar log (.csv, or .parquet with pyarrow)")
    run.add_argument(
        "--json", metavar="PATH", help="write the summary as JSON (also on Ctrl-C: interrupted = true)"
    )
    add_scenario_arguments(run)
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument(
        "--autopilot",
        choices=("embedded", "px4"),
        default="embedded",
        help="who flies: the embedded autopilot (default) or PX4 SITL over TCP 4560+N (lockstep)",
    )
    add_px4_arguments(run)
    add_requirement_arguments(run, always_judged=False)
    add_telemetry_arguments(run, web=True)
    add_mavlink_arguments(run)
    run.set_defaults(func=cmd_run)


def wants_serve(args: argparse.Namespace) -> bool:
    """Serve over MAVLink when asked to, or by default when the embedded autopilot flies the scenario.

    An open-loop scenario (no ``[autopilot]`` table: a fixed hover command or a throttle schedule)
    has nothing a ground station could command, so it runs headless; ``--no-serve`` runs an
    autopilot scenario headless too (as fast as possible unless paced).
    """
    if getattr(args, "autopilot", "embedded") != "embedded" or getattr(args, "no_serve", False):
        return False
    if getattr(args, "serve", False) or getattr(args, "mavlink", None) or getattr(args, "mission", None):
        return True
    if getattr(args, "scenario", None) is None:
        return True  # bare `sitl run`: the default vehicle, served
    from sitl.embedded import autopilot_enabled

    return autopilot_enabled(load_scenario(args.scenario))


def _check_mode(args: argparse.Namespace, served: bool) -> None:
    """Options that cannot work in this mode: a TapError saying why (exit 2), never ignored."""
    px4 = getattr(args, "autopilot", "embedded") == "px4"
    if px4:
        for opt, given in (("--serve", args.serve), ("--mavlink", args.mavlink), ("--mission", args.mission)):
            if given:
                raise TapError(f"{opt}: the embedded autopilot's MAVLink endpoint; with --autopilot px4 "
                               "PX4 itself serves the ground stations (its UDP 14550 / 14540)")  # fmt: skip
    elif not served and args.mavlink:
        raise TapError("--mavlink: links of a served run; drop --no-serve (or use --tlog to record the "
                       "telemetry of a headless run)")  # fmt: skip
    if args.serve and args.no_serve:
        raise TapError("--serve and --no-serve: choose one")
    if not 1 <= (args.vehicles or 1) <= 250:
        raise TapError(f"--vehicles {args.vehicles}: must be 1..250")


def cmd_run(args: argparse.Namespace) -> int:
    """``sitl run``: served or headless, embedded autopilot, PX4 or open loop; returns the exit status."""
    from bridges.mavlink.signing import SigningKeyError
    from bridges.web import WebViewerError

    served = wants_serve(args)
    _check_mode(args, served)
    if (args.vehicles or 1) > 1 and getattr(args, "report", None):
        raise TapError("--report: one flight per report; with --vehicles use --log (one per vehicle)")
    web = None
    report_log = None
    try:
        web = start_web(getattr(args, "web", None))
        report_log = ReportLog(getattr(args, "report", None), args.log)
        return _run(args, served, web, report_log)
    except (WebViewerError, SigningKeyError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        if report_log is not None:
            report_log.cleanup()
        if web is not None:
            web.close()


def _run(args: argparse.Namespace, served: bool, web: Any, report_log: ReportLog) -> int:
    """Compose the vehicles on the run loop, fly them, write ``--json`` / ``--report``, print."""
    from bridges.mavlink.cli import mission_plan, signing_key, vehicle_urls
    from sitl.clock import speed_factor
    from sitl.embedded import scale_link_timeouts
    from sitl.run_loop import (
        SERVED_PACER_RATE_HZ,
        Vehicle,
        ground_scenario,
        run_vehicles,
        vehicle_estimator,
        vehicle_scenario,
        warm_up,
    )

    px4 = getattr(args, "autopilot", "embedded") == "px4"
    if args.scenario is None:
        args.scenario = DEFAULT_GROUND_SCENARIO if served else DEFAULT_SCENARIO
    count = args.vehicles or 1
    overrides = scenario_overrides(args)
    if served:
        overrides.pop("duration", None)
        base = ground_scenario(args.scenario, args.duration or SERVE_FOREVER_S, overrides)
    else:
        if px4 and args.duration is None:
            from bridges.px4.cli import PX4_RUN_DURATION_S

            overrides["duration"] = PX4_RUN_DURATION_S  # a PX4 flight runs until Ctrl-C
        base = load_scenario(args.scenario, overrides)
    if served:
        speed = args.speedup if args.speedup else 1.0
    elif px4:
        speed = None  # the PX4 backend paces (free-run at real time, --speed-factor in lockstep)
    else:
        mode = "realtime" if args.realtime else "speedup" if args.speedup is not None else None
        speed = speed_factor(mode or base.clock.mode, args.speedup or base.clock.speedup)
    plan = mission_plan(args.mission, base)  # checked against the scenario's MIS_DIST_1WP
    key = signing_key(args) if served else None
    live = web_live_url(args, web)
    first_sysid = 1 + (args.instance or 0)
    tlog = open_tlog(args)
    if served and not px4:  # the helper compiles the autopilot's kernels while the vehicles are built
        from sitl.autopilot.estimator import DEFAULT_ESTIMATOR
        from sitl.warm_up import start_helpers

        start_helpers([str(base.autopilot.get("estimator", DEFAULT_ESTIMATOR))])
    vehicles: list[Any] = []
    try:
        for i in range(count):
            scenario = vehicle_scenario(base, i)
            sysid = first_sysid + i
            flyer: Any = "auto"
            if px4:
                from bridges.px4.cli import backend_from_args

                vehicle_args = argparse.Namespace(**{**vars(args), "instance": sysid - 1})
                flyer = backend_from_args(vehicle_args, scenario)
                if tlog is not None and hasattr(flyer, "tlog"):
                    flyer.tlog = tlog  # the PX4 bridge logs every frame in and out
            elif served or plan.items:
                flyer = "embedded"
            log_path = report_log.path if count == 1 else vehicle_path(args.log, sysid, count)
            v = Vehicle(scenario, flyer=flyer, script={} if plan.items else None, mission=plan,
                        auto_start=bool(plan.items), log_path=log_path,
                        taps=telemetry_taps(args, i, count, sysid, live))  # fmt: skip
            if v.embedded is not None and (served or tlog is not None):
                if served:
                    scale_link_timeouts(v.autopilot, speed)
                ep = attach_mavlink(v, vehicle_urls(args, i), sysid, tlog, served)
                if served:
                    if key is not None:
                        ep.set_signing_key(key)
                    # LOG_REQUEST_LIST/DATA serve this run's logs
                    ep.log_files = [p for p in (vehicle_path(args.log, sysid, count), args.tlog) if p]
            elif tlog is not None and not px4:
                raise TapError(f"--tlog: scenario {scenario.meta.name!r} is flown open loop (no [autopilot] "
                               "table), so there is no MAVLink telemetry to record")  # fmt: skip
            vehicles.append(v)
        if served:
            # compile first: the first heartbeat comes from a vehicle that answers
            warm_up([vehicle_estimator(v) for v in vehicles])
            for v in vehicles:
                print(f"sitl: {_ready_line(v, speed)}", file=sys.stderr)
        end_us = min(v.scenario.duration_us for v in vehicles)
        display = None if args.quiet else "status" if served else "progress"
        interrupted, wall, lateness = run_vehicles(
            vehicles, end_us, speed=speed, pacer_rate_hz=SERVED_PACER_RATE_HZ if served else 250,
            display=display, stop_when=None if served else "flight",
            status_prefix=_connect_hint(vehicles[0]) if served else "",
        )  # fmt: skip
    except OSError as exc:  # the run loop stopped and closed everything it had started
        what = "PX4 backend" if px4 else "MAVLink"
        print(f"sitl: {what}: {exc}", file=sys.stderr)  # e.g. the port is in use
        return EXIT_BAD_INPUT
    finally:
        close_tlog(tlog)
    results = [v.result(interrupted, wall, lateness) for v in vehicles]
    docs = []
    for v, r in zip(vehicles, results, strict=True):
        ep = v.endpoint
        extra = {"sysid": ep.sysid, "urls": list(ep.urls)} if served else {}
        docs.append(run_json(v.scenario, r, **extra))
    if getattr(args, "json", None):  # first: a closed stdout must not lose it
        # vehicle 1 at the top level; every vehicle under "vehicles"
        write_json(args.json, {**docs[0], "vehicles": docs} if count > 1 else docs[0])
    if args.log is None:
        for r in results:
            r.log_path = None  # the report's temporary log is no output of the run
    for i, (v, r) in enumerate(zip(vehicles, results, strict=True)):
        if count > 1:
            print(f"vehicle       sysid {first_sysid + i}")
        print(format_summary(v.scenario, r))
        print_tap_lines(v.taps)
    lead = vehicles[0].embedded
    events = [[t * 1e-6, sev, text] for t, sev, text in lead.events] if lead is not None else []
    report = getattr(args, "report", None)
    write_run_report(report, docs[0], report_log.path, command_line(args), events=events)
    code = _judge(args, vehicles, results, first_sysid) if requirements_asked(args) else 0
    linger(web, interrupted)
    return EXIT_INTERRUPTED if interrupted else code


def _judge(args: argparse.Namespace, vehicles: list[Any], results: list[Any], first_sysid: int) -> int:
    """``--junit`` / ``--require-*``: the flight checks of every vehicle (one test case per
    requirement; ``sysid<N>.`` before each name with ``--vehicles``), the verdict line, the exit
    status. Also after Ctrl-C (a served run's usual end): the checks of the flight so far."""
    from dataclasses import replace

    from sitl.requirements import annotate_unmet, standard_requirements

    reqs = []
    for i, r in enumerate(results):
        mine = standard_requirements(r.summary, **requirement_limits(args))
        mine = annotate_unmet(mine, str(r.summary.get("flight_end", "") or ""))
        if len(results) > 1:
            sysid = first_sysid + i
            mine = [replace(q, name=f"sysid{sysid}.{q.name}", description=f"vehicle {sysid} {q.description}")
                    for q in mine]  # fmt: skip
        reqs += mine
    wall = max((r.wall_s for r in results), default=0.0)
    return report_requirements(args, "run", vehicles[0].scenario, reqs, wall)


def _ready_line(vehicle: Any, speed: float) -> str:
    """What a served vehicle tells its user once it answers: where to connect, what it does."""
    ep = vehicle.endpoint
    table = vehicle.embedded.table if vehicle.embedded is not None else {}
    doing = ("flies its mission file" if vehicle.embedded.mission_items else
             "flies its [autopilot] script, then stays served" if table.get("takeoff_s") is not None else
             "on the ground at home, disarmed, waiting for a ground station")  # fmt: skip
    return (f"vehicle sysid {ep.sysid} ready ({doing}): {', '.join(ep.urls)} at {speed:g}x real time; "
            f"connect MAVSDK to {_connect_hint(vehicle).strip()} (Ctrl-C to stop)")  # fmt: skip


def _connect_hint(vehicle: Any) -> str:
    """``udp://:14540 `` for a vehicle sending to 127.0.0.1:14540 (what MAVSDK's system_address is)."""
    from bridges.mavlink.links import parse_url

    ep = vehicle.endpoint
    if not ep.urls:
        return ""
    u = parse_url(ep.urls[0])
    if u.scheme == "udpout":
        return f"udp://:{u.port} "
    return f"{u.scheme}://{u.host}:{u.port} "
