"""``sitl run [SCENARIO]``: fly a scenario (served over MAVLink, or headless) and print its summary."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from bridges.mavlink.cli import add_run_arguments as add_mavlink_arguments
from bridges.px4.cli import add_px4_arguments
from sitl.cli.browser import (
    ReportLog,
    add_report_argument,
    add_web_argument,
    command_line,
    linger,
    start_web,
    web_live_url,
    write_run_report,
)
from sitl.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    add_scenario_arguments,
    format_summary,
    run_json,
    scenario_overrides,
    write_json,
)
from sitl.scenario import load_scenario

DEFAULT_SCENARIO = "hold"  # `sitl run`: take off, hold 5 m, served over MAVLink in real time
# `sitl run --serve` / `--mission` without a scenario: the vehicle waits on the ground at home for
# its ground station or mission file (`--autopilot px4` flies `hold`, also on the ground)
DEFAULT_GROUND_SCENARIO = "hover"


def register(sub: Any) -> None:
    """Add ``sitl run`` to the subcommands."""
    run = sub.add_parser("run", help="run a scenario and print the flight summary")
    run.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help=f"bundled scenario name or path to a .toml (default: {DEFAULT_SCENARIO}; with --serve or "
        f"--mission: {DEFAULT_GROUND_SCENARIO} on the ground)",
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
    add_telemetry_arguments(run)
    add_mavlink_arguments(run)
    run.set_defaults(func=cmd_run)


def add_telemetry_arguments(parser: argparse.ArgumentParser) -> None:
    """The telemetry taps: ``--rerun``, ``--rerun-live``, ``--rerun-rate``, ``--tlog``, ``--can``."""
    tel = parser.add_argument_group("telemetry")
    tel.add_argument("--rerun", metavar="PATH.rrd", help="write a rerun recording of the run")
    tel.add_argument(
        "--rerun-live",
        nargs="?",
        const="spawn",
        metavar="URL",
        help="stream to a rerun viewer: spawn one (needs a display), or connect to URL "
        "(rerun+http://HOST:9876/proxy)",
    )
    tel.add_argument("--rerun-rate", type=float, default=50.0, metavar="HZ", help="rerun sample rate (50)")
    tel.add_argument("--tlog", metavar="PATH", help="MAVLink telemetry log of every frame in and out")
    tel.add_argument(
        "--can", metavar="BUS", help="DroneCAN output: virtual, virtual:NAME or socketcan:IFACE (e.g. vcan0)"
    )
    tel.add_argument("--can-node-id", type=int, default=10, metavar="N", help="DroneCAN node id (10)")
    add_web_argument(tel)
    add_report_argument(tel)


def _default_scenario(args: argparse.Namespace) -> str:
    """The scenario of a ``sitl run`` that names none (see DEFAULT_SCENARIO)."""
    # PX4 flies `hold` (on the ground at home; PX4 ignores its [autopilot] script); --serve and
    # --mission put the open-loop `hover` on the ground (bridges.mavlink.backend.ground_scenario)
    waits_on_ground = getattr(args, "serve", False) or getattr(args, "mission", None)
    return DEFAULT_GROUND_SCENARIO if waits_on_ground else DEFAULT_SCENARIO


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
    from sitl.embedded import autopilot_enabled

    # a scenario error is reported by the normal run path, with its field and range
    try:
        return autopilot_enabled(load_scenario(getattr(args, "scenario", None) or DEFAULT_SCENARIO))
    except ValueError:
        return False


def cmd_run(args: argparse.Namespace) -> int:
    """``sitl run``: served (see :func:`serve`) or headless; returns the exit status."""
    if args.scenario is None:
        args.scenario = _default_scenario(args)
    if wants_serve(args):
        return _serve_with_browser_outputs(args)

    overrides = scenario_overrides(args)
    px4 = getattr(args, "autopilot", None) == "px4"
    if px4 and args.duration is None:
        from bridges.px4.cli import PX4_RUN_DURATION_S

        overrides["duration"] = PX4_RUN_DURATION_S  # a PX4 flight runs until Ctrl-C
    scenario = load_scenario(args.scenario, overrides)
    mode = None
    if args.realtime:
        mode = "realtime"
    elif args.speedup is not None:
        mode = "speedup"
    backend = None
    if px4:
        from bridges.px4.cli import backend_from_args

        backend = backend_from_args(args, scenario)
        mode = "lockstep"  # the PX4 backend paces (free-run at real time, --speed-factor in lockstep)
    from bridges.web import WebViewerError

    web = None
    try:
        web = start_web(getattr(args, "web", None))
        taps = telemetry_taps(args, web_live_url(args, web))
    except WebViewerError as exc:
        if web is not None:
            web.close()
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    report_log = ReportLog(getattr(args, "report", None), args.log)
    try:
        return _run_headless(args, scenario, mode, backend, taps, web, report_log)
    finally:
        report_log.cleanup()
        if web is not None:
            web.close()


def _run_headless(
    args: argparse.Namespace, scenario: Any, mode: str | None, backend: Any, taps: list[Any], web: Any,
    report_log: ReportLog,
) -> int:  # fmt: skip
    """The headless ``sitl run``: fly, write ``--json`` / ``--report``, print, linger for ``--web``."""
    from sitl.runner import run_scenario

    tlog = None
    if args.tlog:
        from bridges.logs.tlog import TlogWriter

        # handed to the MAVLink endpoint / PX4 bridge once they run from here (TlogWriter.write)
        tlog = TlogWriter(args.tlog)
        if backend is not None and hasattr(backend, "tlog"):
            backend.tlog = tlog  # the PX4 bridge logs every frame in and out
    try:
        result = run_scenario(
            scenario,
            log_path=report_log.path,
            clock_mode=mode,
            speedup=args.speedup,
            progress=not args.quiet,
            taps=taps,
            backend=backend,
        )
    except OSError as exc:
        if backend is None:
            raise
        print(f"sitl: PX4 backend: {exc}", file=sys.stderr)  # e.g. the port is in use
        return EXIT_BAD_INPUT
    finally:
        if tlog is not None:
            tlog.close()
    if tlog is not None:
        print(f"tlog          {tlog.path} ({tlog.frames_written} frames)")
    doc = run_json(scenario, result)
    if getattr(args, "json", None):  # first: a closed stdout must not lose it
        write_json(args.json, doc)
    if args.log is None:
        result.log_path = None  # the report's temporary log is no output of the run
    print(format_summary(scenario, result))
    print_tap_lines(taps)
    write_run_report(getattr(args, "report", None), doc, report_log.path, command_line(args))
    linger(web, result.interrupted)
    return EXIT_INTERRUPTED if result.interrupted else 0


def print_tap_lines(taps: list[Any]) -> None:
    """One summary line per tap that wrote something (rerun file, DroneCAN node)."""
    for tap in taps:
        if getattr(tap, "path", None) is not None:
            print(f"rerun         {tap.path} ({tap.samples} samples at {tap.rate_hz:g} Hz)")
        if getattr(tap, "stats", None) is not None:
            st = tap.stats
            print(
                f"dronecan      node {tap.node_id} on {tap.bus_spec}: {st['sent_transfers']} transfers, "
                f"{st['dropped']} dropped, {st['bus_errors']} bus errors"
            )


def telemetry_taps(args: argparse.Namespace, live: str | None = None) -> list[Any]:
    """The telemetry taps asked for on the command line (rerun, DroneCAN). ``live``: the rerun
    recorder's live sink (default ``--rerun-live``; the web viewer's gRPC URL with ``--web``)."""
    taps: list[Any] = []
    live = live if live is not None else getattr(args, "rerun_live", None)
    if getattr(args, "rerun", None) or live:
        from bridges.rerun import RerunRecorder

        taps.append(RerunRecorder(args.rerun, live=live, rate_hz=args.rerun_rate))
    if getattr(args, "can", None):
        from bridges.can import DroneCanNode

        taps.append(DroneCanNode(args.can, node_id=args.can_node_id))
    return taps


def served_scenario(args: argparse.Namespace, duration_s: float) -> Any:
    """The scenario of a served run or ``sitl fly``: the vehicle on the ground at home."""
    from bridges.mavlink.backend import ground_scenario
    from sitl.embedded import autopilot_enabled

    overrides: dict[str, Any] = scenario_overrides(args)
    overrides.pop("duration", None)  # ground_scenario's duration below
    name = getattr(args, "scenario", None) or DEFAULT_GROUND_SCENARIO
    if getattr(args, "duration", None) is None:
        # a scenario the autopilot flies (e.g. the default `hold`) runs for its own duration; an
        # open-loop scenario served on request becomes a vehicle waiting on the ground for an hour
        own = load_scenario(name, overrides)
        if autopilot_enabled(own):
            duration_s = own.meta.duration_s
    return ground_scenario(name, getattr(args, "duration", None) or duration_s, overrides)


def _serve_with_browser_outputs(args: argparse.Namespace) -> int:
    """A served run with ``--web`` (vehicle 1 streamed to the web viewer) and ``--report``."""
    from bridges.web import WebViewerError

    if (getattr(args, "web", None) is not None) and (getattr(args, "vehicles", 1) or 1) > 1:
        print("sitl: --web: one viewer stream per run; with --vehicles use --rerun PATH.rrd", file=sys.stderr)
        return EXIT_BAD_INPUT
    web = None
    try:
        web = start_web(getattr(args, "web", None))
        taps = []
        if web is not None:  # the web viewer's recorder (also writes --rerun PATH when given)
            from bridges.rerun import RerunRecorder

            live = web_live_url(args, web)
            taps.append(RerunRecorder(getattr(args, "rerun", None), live=live, rate_hz=args.rerun_rate))
    except WebViewerError as exc:
        if web is not None:
            web.close()
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    report_log = ReportLog(getattr(args, "report", None), getattr(args, "log", None))
    try:
        return serve(args, taps=taps, web=web, report_log=report_log)
    finally:
        report_log.cleanup()
        if web is not None:
            web.close()


def serve(
    args: argparse.Namespace,
    taps: list[Any] | None = None,
    web: Any = None,
    report_log: ReportLog | None = None,
) -> int:
    """``sitl run`` with MAVLink: real time (or ``--speedup N``), live status, until Ctrl-C.

    ``taps`` fly with vehicle 1 (the ``--web`` recorder); ``report_log`` gives vehicle 1's log
    for ``--report``; ``web`` is kept serving after a run that ended by itself."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for, scale_link_timeouts
    from bridges.mavlink.cli import mission_items, signing_key, vehicle_urls
    from bridges.mavlink.mission_files import MissionFileError
    from bridges.mavlink.signing import SigningKeyError
    from sitl.served import SERVE_DURATION_S, fly_vehicles, vehicle_log_path, vehicle_scenario
    from sitl.simulation import Simulation

    count = getattr(args, "vehicles", 1) or 1
    if not 1 <= count <= 250:
        print(f"sitl: --vehicles {count}: must be 1..250", file=sys.stderr)
        return EXIT_BAD_INPUT
    base = served_scenario(args, SERVE_DURATION_S)
    speed = args.speedup if getattr(args, "speedup", None) else 1.0
    try:
        items = mission_items(args.mission, base)
        key = signing_key(args)
    except (MissionFileError, SigningKeyError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    n = args.instance or 0
    scenarios, backends, tlog = [], [], None
    if getattr(args, "tlog", None):
        from bridges.logs.tlog import TlogWriter

        tlog = TlogWriter(args.tlog)  # one tlog of every vehicle's frames
    for i in range(count):
        scenario = vehicle_scenario(base, i)
        sim = Simulation(scenario)
        ap = autopilot_for(sim)
        scale_link_timeouts(ap, speed)
        backend = MavlinkAutopilotBackend(
            ap,
            urls=vehicle_urls(args, i),
            sysid=1 + n + i,
            mission_items=items,
            auto_start=bool(items),
            script=None if items else scenario.autopilot,  # e.g. `hold`: take off, hold 5 m
        )
        backend.sim = sim
        backend.endpoint.tlog = tlog
        if key is not None:
            backend.endpoint.set_signing_key(key)
        scenarios.append(scenario)
        backends.append(backend)
        print(f"sitl: vehicle sysid {1 + n + i} on {', '.join(backend.endpoint.urls)} at {speed:g}x real "
              "time (Ctrl-C to stop)", file=sys.stderr)  # fmt: skip
    log_arg = report_log.path if report_log is not None else getattr(args, "log", None)
    log_paths = [vehicle_log_path(log_arg, b.endpoint.sysid, count) for b in backends]
    for b, path in zip(backends, log_paths, strict=True):  # LOG_REQUEST_LIST/DATA serve this run's logs
        b.endpoint.log_files = [p for p in (path, getattr(args, "tlog", None)) if p]
    try:
        results = fly_vehicles(scenarios, backends, speed, bool(getattr(args, "quiet", False)),
                               stop_when_done=False, log_paths=log_paths, taps=taps)  # fmt: skip
    finally:
        close_tlog(tlog)
    docs = [
        run_json(sc, r, sysid=b.endpoint.sysid, urls=list(b.endpoint.urls))
        for sc, r, b in zip(scenarios, results, backends, strict=True)
    ]
    if getattr(args, "json", None):  # vehicle 1 at the top level; every vehicle under "vehicles"
        write_json(args.json, {**docs[0], "vehicles": docs} if count > 1 else docs[0])
    for sc, r, b in zip(scenarios, results, backends, strict=True):
        if count > 1:
            print(f"vehicle       sysid {b.endpoint.sysid}")
        if getattr(args, "log", None) is None:
            r.log_path = None  # the report's temporary log is no output of the run
        print(format_summary(sc, r))
    print_tap_lines(taps or [])
    if report_log is not None:
        events = [[t * 1e-6, sev, text] for t, sev, text in backends[0].events]
        write_run_report(report_log.report, docs[0], log_paths[0], command_line(args), events=events)
    linger(web, results[0].interrupted)
    return EXIT_INTERRUPTED if results[0].interrupted else 0


def close_tlog(tlog: Any) -> None:
    """Close a TlogWriter (None: nothing) and print its summary line."""
    if tlog is not None:
        tlog.close()
        print(f"tlog          {tlog.path} ({tlog.frames_written} frames)")
