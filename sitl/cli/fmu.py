"""``sitl fmu export``: the vehicle as an FMI 2.0 co-simulation FMU (``bridges/fmi/cli.py``)."""

from __future__ import annotations

from typing import Any

from bridges.fmi.cli import add_fmu_parser


def register(sub: Any) -> None:
    """Add ``sitl fmu`` to the subcommands."""
    add_fmu_parser(sub)
