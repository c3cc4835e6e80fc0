"""The ``sitl`` command line: ``sitl run [SCENARIO]``, ``sitl scenarios``, ``sitl study paper``.

Errors in scenario or airframe files are printed as the loaders word them (file, field, value,
allowed range) and the command exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bridges.px4.cli import add_px4_arguments
from sitl.scenario import ScenarioError, list_scenarios, load_scenario
from sitl.study.cli import add_study_parser
from vehicle.airframe import AirframeError

DEFAULT_SCENARIO = "hold"  # `sitl run`: take off, hold 5 m, served over MAVLink in real time
# `sitl run --serve` / `--mission` without a scenario: the vehicle waits on the ground at home for
# its ground station or mission file (`--autopilot px4` flies `hold`, also on the ground)
DEFAULT_GROUND_SCENARIO = "hover"
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _fmt_kj(j: float) -> str:
    return f"{j / 1000.0:.2f} kJ"


def format_summary(scenario: Any, result: Any) -> str:
    """The human-readable flight summary printed at the end of a run."""
    s = result.summary
    pt = scenario.powertrain
    models = f"motor {pt.motor}, battery {pt.battery or 'airframe'}, converter {pt.converter}"
    lines = [
        f"scenario      {scenario.meta.name}  (airframe {scenario.meta.airframe}, "
        f"fidelity {scenario.meta.fidelity}: {models})",
        f"sim time      {s['sim_time_s']:.3f} s    wall time {result.wall_s:.3f} s    "
        f"real-time factor {result.real_time_factor:.1f}x"
        + ("    (interrupted)" if result.interrupted else ""),
        "energy        motors "
        + _fmt_kj(s["energy_motors_j"])
        + "  ["
        + "  ".join(_fmt_kj(e) for e in s["energy_per_motor_j"])
        + "]"
        + f"   loads {_fmt_kj(s['energy_loads_j'])}   battery {_fmt_kj(s['energy_battery_j'])}",
        f"battery       min bus voltage {s['min_bus_voltage_v']:.3f} V    final state of charge "
        f"{100 * s['final_soc']:.2f} %    cut-off {'YES' if s['battery_cut_off'] else 'no'}",
        f"flight        max altitude {s['max_altitude_m']:.2f} m    "
        f"final altitude {s['final_altitude_m']:.2f} m    "
        + (
            f"impact speed {s['impact_speed_m_s']:.2f} m/s"
            if s["impact_speed_m_s"] is not None and s["touchdowns"] > 0
            else "no impact"
        ),
    ]
    if result.lateness_ms:
        lat = result.lateness_ms
        lines.append(
            f"pacing        lateness p50 {lat['p50']:.2f} ms  p95 {lat['p95']:.2f} ms  "
            f"p99 {lat['p99']:.2f} ms  max {lat['max']:.2f} ms"
        )
    if result.log_path is not None:
        lines.append(f"log           {result.log_path} ({result.log_rows} rows)")
    return "\n".join(lines)


def parse_set(items: Sequence[str] | None) -> dict[str, str]:
    """``--set KEY=VALUE`` (repeatable) -> {dotted scenario path: text}; the text is read as a TOML
    literal for non-string fields by :func:`sitl.scenario.apply_overrides`, which checks it."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError([f"--set {item!r}: expected KEY=VALUE, e.g. payload.mass_kg=0.5"])
        out[key.strip()] = value.strip()
    return out


def scenario_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The scenario overrides of ``sitl run`` / ``sitl fly`` / ``sitl endurance`` options:
    ``--set`` first, then ``--airframe`` / ``--payload-kg`` (which win), seed and duration last."""
    overrides: dict[str, object] = dict(parse_set(getattr(args, "set", None)))
    if getattr(args, "airframe", None):
        overrides["scenario.airframe"] = args.airframe
    if getattr(args, "payload_kg", None) is not None:
        overrides["payload.mass_kg"] = args.payload_kg
    if getattr(args, "seed", None) is not None:
        overrides["seed"] = args.seed
    if getattr(args, "duration", None) is not None:
        overrides["duration"] = args.duration
    return overrides


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None  # strict JSON has no inf/nan
    if isinstance(x, list):
        return [_finite(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return x


def run_json(scenario: Any, result: Any, **extra: Any) -> dict[str, Any]:
    """The ``--json`` document of a run: ``Simulation.summary()`` keys (SI) plus ``wall_s``,
    ``real_time_factor``, ``interrupted``, the scenario's name, seed and airframe, and ``extra``."""
    doc: dict[str, Any] = {
        "scenario": scenario.meta.name,
        "seed": scenario.meta.seed,
        "airframe": scenario.meta.airframe,
        **result.summary,
        "wall_s": result.wall_s,
        "real_time_factor": result.real_time_factor,
        "interrupted": bool(result.interrupted),
    }
    if getattr(result, "log_path", None) is not None:
        doc["log"] = str(result.log_path)
        doc["log_rows"] = result.log_rows
    doc.update(extra)
    return _finite(doc)


def write_json(path: str | Path, doc: Mapping[str, Any]) -> None:
    """Write ``doc`` as indented JSON (parents created)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def _default_scenario(args: argparse.Namespace) -> str:
    """The scenario of a ``sitl run`` that names none (see DEFAULT_SCENARIO)."""
    # PX4 flies `hold` (on the ground at home; PX4 ignores its [autopilot] script); --serve and
    # --mission put the open-loop `hover` on the ground (bridges.mavlink.backend.ground_scenario)
    waits_on_ground = getattr(args, "serve", False) or getattr(args, "mission", None)
    return DEFAULT_GROUND_SCENARIO if waits_on_ground else DEFAULT_SCENARIO


def _cmd_run(args: argparse.Namespace) -> int:
    from bridges.mavlink import cli_serve  # MAVLink serving (issue 4): --serve/--mavlink/--mission/--instance

    if args.scenario is None:
        args.scenario = _default_scenario(args)
    if cli_serve.wants_serve(args):
        return cli_serve.serve(args)
    from sitl.runner import run_scenario  # imported late: it compiles the kernel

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
    taps = _telemetry_taps(args)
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
            log_path=args.log,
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
    if getattr(args, "json", None):  # first: a closed stdout must not lose it
        write_json(args.json, run_json(scenario, result))
    print(format_summary(scenario, result))
    for tap in taps:
        if getattr(tap, "path", None) is not None:
            print(f"rerun         {tap.path} ({tap.samples} samples at {tap.rate_hz:g} Hz)")
        if getattr(tap, "stats", None) is not None:
            st = tap.stats
            print(
                f"dronecan      node {tap.node_id} on {tap.bus_spec}: {st['sent_transfers']} transfers, "
                f"{st['dropped']} dropped, {st['bus_errors']} bus errors"
            )
    return EXIT_INTERRUPTED if result.interrupted else 0


def _telemetry_taps(args: argparse.Namespace) -> list[Any]:
    """The telemetry taps asked for on the command line (rerun, DroneCAN)."""
    taps: list[Any] = []
    if getattr(args, "rerun", None) or getattr(args, "rerun_live", None):
        from bridges.rerun import RerunRecorder

        taps.append(RerunRecorder(args.rerun, live=args.rerun_live, rate_hz=args.rerun_rate))
    if getattr(args, "can", None):
        from bridges.can import DroneCanNode

        taps.append(DroneCanNode(args.can, node_id=args.can_node_id))
    return taps


def _cmd_plot(args: argparse.Namespace) -> int:
    from bridges.logs.plot import plot_log

    try:
        paths = plot_log(args.log, args.out)
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        print(f"sitl plot: {args.log}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in paths:
        print(path)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bridges.rerun.viewer import ViewerError, open_recording

    path = Path(args.recording)
    try:
        open_recording(path)
    except ViewerError as exc:
        print(f"sitl view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def add_requirement_arguments(parser: argparse.ArgumentParser) -> None:
    """``--junit PATH`` and the ``--require-*`` limits of ``sitl endurance`` and ``sitl fly``."""
    g = parser.add_argument_group("requirements (exit 1 with one line when one is not met)")
    g.add_argument("--junit", metavar="PATH", help="JUnit XML report, one test case per requirement")
    g.add_argument("--require-flight-time", type=float, metavar="MIN", help="flight time at least MIN [min]")
    g.add_argument("--require-landing-soc", type=float, metavar="PCT", help="landing state of charge [%%]")
    g.add_argument("--require-min-voltage", type=float, metavar="V", help="bus voltage never below V [V]")
    g.add_argument(
        "--max-impact", type=float, default=2.0, metavar="M_S", help="no crash: touchdown at most M_S (2.0)"
    )


def requirement_limits(args: argparse.Namespace) -> dict[str, float | None]:
    """The ``standard_requirements`` keywords from :func:`add_requirement_arguments` options."""
    return {
        "flight_time_min": getattr(args, "require_flight_time", None),
        "landing_soc_pct": getattr(args, "require_landing_soc", None),
        "min_voltage_v": getattr(args, "require_min_voltage", None),
        "max_impact_m_s": getattr(args, "max_impact", 2.0),
    }


def report_requirements(
    args: argparse.Namespace, command: str, scenario: Any, requirements: list[Any], wall_s: float
) -> int:
    """Write ``--junit`` (when asked), print the one verdict line, return the exit status."""
    from sitl.junit import write_junit
    from sitl.requirements import exit_code_and_line

    if getattr(args, "junit", None):
        write_junit(
            args.junit,
            f"{command}.{scenario.meta.name}",
            requirements,
            wall_s,
            properties={"scenario": scenario.meta.name, "seed": scenario.meta.seed,
                        "airframe": scenario.meta.airframe},
        )  # fmt: skip
    code, line = exit_code_and_line(requirements)
    gated = any(r.gated for r in requirements)
    if code:
        print(f"sitl {command}: {line}", file=sys.stderr)
    elif gated:
        print(f"requirements  {line}")
    return code


def _cmd_endurance(args: argparse.Namespace) -> int:
    from sitl.endurance import format_report, requirements, run_endurance
    from sitl.endurance import write_json as write_endurance_json

    scenario = load_scenario(args.scenario, scenario_overrides(args))
    result = run_endurance(scenario)
    print(format_report(result))
    if args.json:
        write_endurance_json(result, args.json)
    reqs = requirements(result, **requirement_limits(args))
    return report_requirements(args, "endurance", scenario, reqs, result.wall_s)


def _cmd_scenarios(_args: argparse.Namespace) -> int:
    for name, description in list_scenarios():
        print(f"{name:<16} {description}")
    return 0


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable), ``--airframe``, ``--payload-kg``: scenario overrides."""
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario field by its dotted path (repeatable), e.g. payload.mass_kg=0.5, "
        "powertrain.battery=shepherd, wind.velocity_ned_m_s=[2,0,0]",
    )
    parser.add_argument("--airframe", metavar="NAME|PATH", help="override scenario.airframe (iris, paper)")
    parser.add_argument("--payload-kg", type=float, metavar="KG", help="override payload.mass_kg [kg]")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sitl`` command."""
    parser = argparse.ArgumentParser(
        prog="sitl", description="Quadrotor + power-system MAVLink SITL simulator"
    )
    sub = parser.add_subparsers(dest="command", required=True)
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
    tel = run.add_argument_group("telemetry")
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
    run.set_defaults(func=_cmd_run)
    from bridges.mavlink import cli_serve  # noqa: PLC0415  (issue 4: MAVLink options and `sitl fly`)

    cli_serve.add_run_arguments(run)
    cli_serve.add_fly_command(sub)
    plot = sub.add_parser("plot", help="draw the standard figures (PNG) of a columnar log")
    plot.add_argument("log", metavar="LOG", help="a --log file (.csv or .parquet)")
    plot.add_argument("--out", metavar="DIR", help="output folder (default: <LOG stem>_plots)")
    plot.set_defaults(func=_cmd_plot)
    view = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer")
    view.add_argument("recording", metavar="PATH.rrd")
    view.set_defaults(func=_cmd_view)
    endu = sub.add_parser("endurance", help="fly until the battery failsafe lands the vehicle; report")
    endu.add_argument("scenario", nargs="?", default="endurance", help="scenario (default: endurance)")
    endu.add_argument("--seed", type=int, help="override scenario.seed")
    endu.add_argument("--duration", type=float, help="cap on the simulated time [s]")
    endu.add_argument("--json", metavar="PATH", help="write the report as JSON")
    add_scenario_arguments(endu)
    add_requirement_arguments(endu)
    endu.set_defaults(func=_cmd_endurance)
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(func=_cmd_scenarios)
    add_study_parser(sub)  # `sitl study paper` (its runs are imported when it runs)
    return parser


def _raise_keyboard_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def install_stop_signals() -> None:
    """Make SIGINT and SIGTERM end a run the way Ctrl-C does: summary printed, logs flushed.

    A job started in the background by a non-interactive shell (CI runners, ``cmd &``) inherits
    SIGINT as *ignored*, and Python then never raises KeyboardInterrupt; SIGTERM (``docker stop``,
    CI time-outs) would kill without flushing. Only the main thread can install handlers.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console command."""
    args = build_parser().parse_args(argv)
    install_stop_signals()
    try:
        return args.func(args)
    except (ScenarioError, AirframeError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
