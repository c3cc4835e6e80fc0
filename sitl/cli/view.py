"""``sitl view PATH.rrd``: open a rerun recording in the viewer."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sitl.cli.common import EXIT_BAD_INPUT


def register(sub: Any) -> None:
    """Add ``sitl view`` to the subcommands."""
    view = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer")
    view.add_argument("recording", metavar="PATH.rrd")
    view.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    """Open the recording; exit 2 with one line when it cannot be opened."""
    from bridges.rerun.viewer import ViewerError, open_recording

    try:
        open_recording(Path(args.recording))
    except ViewerError as exc:
        print(f"sitl view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0
