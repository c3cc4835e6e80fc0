"""``sitl scenarios``: list the bundled scenarios."""

from __future__ import annotations

import argparse
from typing import Any

from sitl.scenario import list_scenarios


def register(sub: Any) -> None:
    """Add ``sitl scenarios`` to the subcommands."""
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(func=cmd_scenarios)


def cmd_scenarios(_args: argparse.Namespace) -> int:
    """One line per bundled scenario: name and description."""
    for name, description in list_scenarios():
        print(f"{name:<16} {description}")
    return 0
