"""``sitl view PATH.rrd``: open a rerun recording in the viewer (``--web [PORT]``: in a browser)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sitl.cli.browser import add_web_argument, linger, start_web
from sitl.cli.common import EXIT_BAD_INPUT


def register(sub: Any) -> None:
    """Add ``sitl view`` to the subcommands."""
    view = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer, or in a browser")
    view.add_argument("recording", metavar="PATH.rrd")
    add_web_argument(view)
    view.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    """Open the recording (``--web``: serve it until Ctrl-C); exit 2 with one line when it cannot."""
    if getattr(args, "web", None) is not None:
        from bridges.web import WebViewerError

        try:
            web = start_web(args.web, recording=Path(args.recording))
        except WebViewerError as exc:
            print(f"sitl view: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        linger(web, interrupted=False)
        return 0
    from bridges.rerun.viewer import ViewerError, open_recording

    try:
        open_recording(Path(args.recording))
    except ViewerError as exc:
        print(f"sitl view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0
