"""The ``sitl`` command line: one module per subcommand, registered in :data:`COMMANDS`.

A subcommand is a module of this package with ``register(sub)`` (``sub`` is argparse's
subparsers object): it adds its parser and sets ``func`` to a ``(args) -> exit status`` function.
Adding one is that module plus one entry in :data:`COMMANDS`. Bridges own their argument groups
(``bridges/px4/cli.py``, ``bridges/mavlink/cli.py``) and import nothing from here.

Errors in scenario or airframe files are printed as the loaders word them (file, field, value,
allowed range) and the command exits with status 2; Ctrl-C / SIGTERM exit 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from bridges.mavlink.links import LinkUrlError
from bridges.mavlink.mission_files import MissionFileError
from sitl.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    add_requirement_arguments,
    add_scenario_arguments,
    format_summary,
    ignore_stop_signals_after_a_stop,
    install_stop_signals,
    parse_set,
    report_requirements,
    requirement_limits,
    run_json,
    scenario_overrides,
    write_json,
)
from sitl.cli.taps import TapError
from sitl.scenario import ScenarioError
from vehicle.airframe import AirframeError

# the subcommands, in the order `sitl --help` lists them: module sitl.cli.<name> has register(sub)
COMMANDS = ("run", "fly", "plot", "view", "endurance", "sweep", "scenarios", "study", "fmu")

__all__ = [
    "COMMANDS",
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "add_requirement_arguments",
    "add_scenario_arguments",
    "build_parser",
    "format_summary",
    "install_stop_signals",
    "main",
    "parse_set",
    "report_requirements",
    "requirement_limits",
    "run_json",
    "scenario_overrides",
    "write_json",
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sitl`` command (every subcommand of :data:`COMMANDS`)."""
    parser = argparse.ArgumentParser(
        prog="sitl", description="Quadrotor + power-system MAVLink SITL simulator"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"sitl.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console command."""
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed, for the --report header
    install_stop_signals()
    try:
        return args.func(args)
    except (ScenarioError, AirframeError, TapError, MissionFileError, LinkUrlError) as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        ignore_stop_signals_after_a_stop()
