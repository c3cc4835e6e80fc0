"""``sitl study paper``: the paper's studies (the parser lives in :mod:`sitl.study.cli`)."""

from __future__ import annotations

from typing import Any

from sitl.study.cli import add_study_parser


def register(sub: Any) -> None:
    """Add ``sitl study`` to the subcommands (its runs are imported when it runs)."""
    add_study_parser(sub)
