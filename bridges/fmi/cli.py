"""``sitl fmu export``: the argument parser and the command (registered by ``sitl/cli/fmu.py``).

Imports nothing from ``sitl.cli`` (bridges own their parsers); pythonfmu is imported only when an
FMU is written, so ``sitl --help`` works without the ``fmi`` extra.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

EXIT_BAD_INPUT = 2


def add_fmu_parser(sub: Any) -> None:
    """Add ``sitl fmu export`` to the subcommands ``sub`` (argparse subparsers)."""
    fmu = sub.add_parser("fmu", help="FMI 2.0: export the vehicle as a co-simulation FMU")
    actions = fmu.add_subparsers(dest="fmu_command", required=True)
    export = actions.add_parser(
        "export",
        help="write the vehicle and its powertrain as an FMI 2.0 co-simulation FMU",
        description="Inputs throttle_0..3 (PX4 order), wind, payload mass; outputs position, "
        "attitude, rates, altitude, bus voltage, battery current, SoC, motor currents and speeds.",
    )
    export.add_argument(
        "scenario",
        nargs="?",
        metavar="SCENARIO",
        help="take the vehicle (airframe, fidelity, initial state, physics rate) from this scenario "
        "(default: the iris quad on the ground at home, fidelity 4, 1 kHz)",
    )
    export.add_argument("--airframe", metavar="NAME|PATH", help="bundled airframe name or airframe TOML")
    export.add_argument("--fidelity", type=int, metavar="N", help="fidelity level 1..4 (paper Table 1)")
    export.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="any scenario field by its dotted path"
    )
    export.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")
    export.set_defaults(func=cmd_export)


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    from sitl.scenario import ScenarioError

    out: dict[str, object] = {}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError([f"--set {item!r}: expected KEY=VALUE, e.g. initial.on_ground=false"])
        out[key.strip()] = value.strip()
    if args.airframe:
        out["scenario.airframe"] = args.airframe
    if args.fidelity is not None:
        out["scenario.fidelity"] = args.fidelity
    return out


def cmd_export(args: argparse.Namespace) -> int:
    """Write the FMU; prints its path. Bad input: one line, exit 2."""
    from bridges.fmi.export import export_fmu, vehicle_scenario

    if not str(args.out).endswith(".fmu"):
        print(f"sitl fmu export: --out {args.out}: an FMU file name ends in .fmu", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        import pythonfmu  # noqa: F401
    except ImportError:
        print("sitl fmu export: needs pythonfmu (pip install 'quadsitl[fmi]')", file=sys.stderr)
        return EXIT_BAD_INPUT
    scenario = vehicle_scenario(args.scenario, _overrides(args))  # ScenarioError: exit 2 in sitl.cli
    path = export_fmu(scenario, args.out)
    print(path)
    return 0
