"""The ``sitl`` command line: ``sitl run [SCENARIO]``, ``sitl scenarios``.

Errors in scenario or airframe files are printed as the loaders word them (file, field, value,
allowed range) and the command exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from sitl.scenario import ScenarioError, list_scenarios, load_scenario
from vehicle.airframe import AirframeError

DEFAULT_SCENARIO = "hover"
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


def _cmd_run(args: argparse.Namespace) -> int:
    from sitl.runner import run_scenario  # imported late: it compiles the kernel

    overrides: dict[str, object] = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.duration is not None:
        overrides["duration"] = args.duration
    scenario = load_scenario(args.scenario, overrides)
    mode = None
    if args.realtime:
        mode = "realtime"
    elif args.speedup is not None:
        mode = "speedup"
    result = run_scenario(
        scenario, log_path=args.log, clock_mode=mode, speedup=args.speedup, progress=not args.quiet
    )
    print(format_summary(scenario, result))
    return EXIT_INTERRUPTED if result.interrupted else 0


def _cmd_scenarios(_args: argparse.Namespace) -> int:
    for name, description in list_scenarios():
        print(f"{name:<16} {description}")
    return 0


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
        default=DEFAULT_SCENARIO,
        help=f"bundled scenario name or path to a .toml (default: {DEFAULT_SCENARIO})",
    )
    run.add_argument("--seed", type=int, help="override scenario.seed")
    run.add_argument("--duration", type=float, help="override scenario.duration_s [s]")
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--realtime", action="store_true", help="pace the simulation at real time")
    pace.add_argument("--speedup", type=float, metavar="N", help="pace the simulation at N x real time")
    run.add_argument("--log", metavar="PATH", help="columnar log (.csv, or .parquet with pyarrow)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(func=_cmd_scenarios)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console command."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, AirframeError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
