"""``sitl plot LOG``: draw the standard figures (PNG) of a columnar log."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from sitl.cli.common import EXIT_BAD_INPUT


def register(sub: Any) -> None:
    """Add ``sitl plot`` to the subcommands."""
    plot = sub.add_parser("plot", help="draw the standard figures (PNG) of a columnar log")
    plot.add_argument("log", metavar="LOG", help="a --log file (.csv or .parquet)")
    plot.add_argument("--out", metavar="DIR", help="output folder (default: <LOG stem>_plots)")
    plot.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw the figures; one line per PNG written, exit 2 on an unreadable log."""
    from bridges.logs.plot import plot_log

    try:
        paths = plot_log(args.log, args.out)
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        print(f"sitl plot: {args.log}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in paths:
        print(path)
    return 0
