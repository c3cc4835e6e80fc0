"""What a browser shows of a run: ``--web [PORT]`` (rerun's web viewer, live) and ``--report FILE.html``.

Shared by the subcommands that fly (``sitl run``, ``sitl fly``, ``sitl endurance``; ``sitl view
--web`` serves a recording). Nothing here imports a bridge at parser-build time.

``--web``: :func:`start_web` starts the server (:class:`bridges.web.WebViewer`) before the run and
prints where to open it; the run's rerun recorder streams to it (:func:`web_live_url`); after a
run that ended by itself, :func:`linger` keeps serving the finished flight until Ctrl-C.

``--report``: :func:`report_log_path` gives the columnar log the report is drawn from (the
``--log`` file, or a temporary one), :func:`write_run_report` writes the page after the run.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

DEFAULT_WEB_PORT = 9090  # bridges.web.server.DEFAULT_WEB_PORT (not imported: parser-build time)


def add_web_argument(parser: argparse.ArgumentParser) -> None:
    """``--web [PORT]``: serve rerun's web viewer of the run on 127.0.0.1:PORT (default 9090)."""
    parser.add_argument(
        "--web",
        nargs="?",
        type=int,
        const=DEFAULT_WEB_PORT,
        default=None,
        metavar="PORT",
        help=f"serve the live 3D view and plots in a browser at http://127.0.0.1:PORT (default "
        f"{DEFAULT_WEB_PORT}; its data on PORT+1); kept up after the run until Ctrl-C",
    )


def add_report_argument(parser: argparse.ArgumentParser) -> None:
    """``--report FILE.html``: the self-contained HTML flight report."""
    parser.add_argument(
        "--report",
        metavar="FILE.html",
        help="write an HTML flight report (verdicts, summary, plots, events; opens offline)",
    )


def start_web(port: int | None, recording: str | Path | None = None) -> Any:
    """Start the web viewer on ``port`` (``None``: no viewer) and print where to open it (stderr).

    Raises :class:`bridges.web.WebViewerError` (bad port, port in use, no rerun) with one line.
    """
    if port is None:
        return None
    import socket

    from bridges.web import WebViewer

    web = WebViewer(port, recording=recording).start()
    print(
        f"sitl: web viewer at {web.url}\n"
        f"sitl:   from another machine: ssh -N -L {web.web_port}:127.0.0.1:{web.web_port} "
        f"-L {web.grpc_port}:127.0.0.1:{web.grpc_port} {socket.gethostname()}, then open the same URL there",
        file=sys.stderr,
    )
    return web


def web_live_url(args: argparse.Namespace, web: Any) -> str | None:
    """The ``live`` sink of the run's rerun recorder: the web viewer's gRPC server, else
    ``--rerun-live``. Both at once is refused (one live sink per recorder)."""
    live = getattr(args, "rerun_live", None)
    if web is None:
        return live
    if live is not None:
        from bridges.web import WebViewerError

        raise WebViewerError("--web and --rerun-live: pick one live viewer")
    return web.grpc_url


def linger(web: Any, interrupted: bool) -> None:
    """After a run that ended by itself, keep the finished flight served until Ctrl-C; then stop."""
    if web is None:
        return
    try:
        if not interrupted and web.running():
            what = "the recording" if web.recording is not None else "the finished flight"
            print(
                f"sitl: web viewer serving {what} at {web.url} (Ctrl-C to stop)",
                file=sys.stderr,
                flush=True,
            )
            web.wait_forever()
    finally:
        web.close()


class ReportLog:
    """The log a report is drawn from: ``--log`` when given, else a temporary one removed after:
    Parquet when pyarrow is installed (it costs the hot loop ~nothing and reads back in a blink;
    a CSV of a 16-minute flight takes seconds to format and ~10 s to parse), else CSV."""

    def __init__(self, report: str | None, log: str | None) -> None:
        self.report = report
        self._tmp: str | None = None
        if report is None or log is not None:
            self.path = log
        else:
            self._tmp = tempfile.mkdtemp(prefix="sitl-report-")
            self.path = str(Path(self._tmp) / f"flight{_fast_log_suffix()}")

    def cleanup(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def _fast_log_suffix() -> str:
    import importlib.util

    return ".parquet" if importlib.util.find_spec("pyarrow") is not None else ".csv"


def write_run_report(
    report: str | None,
    summary: Mapping[str, Any],
    log_path: str | Path | None,
    command: str,
    requirements: Sequence[Any] | None = None,
    events: Sequence[Any] = (),
) -> Path | None:
    """Write ``--report`` (when asked) and print its line; returns its path."""
    if report is None:
        return None
    from sitl.report import write_report

    path = write_report(
        report, summary=summary, requirements=requirements, log_path=log_path, events=events, command=command
    )
    print(f"report        {path}")
    return path


def command_line(args: argparse.Namespace) -> str:
    """The command as typed, for the report's header (``sitl run hover --duration 5``)."""
    import shlex

    argv = getattr(args, "argv", None)
    return shlex.join(["sitl", *(sys.argv[1:] if argv is None else argv)])
