"""The telemetry taps of every command (``--log``, ``--rerun``, ``--rerun-live``, ``--tlog``, ``--can``).

One place builds them from the options, per vehicle of ``--vehicles N`` (a file tap gets
``<stem>.vehicle<sysid><suffix>``, the DroneCAN node id is shifted by the vehicle's index), opens
the tlog (wall-clock stamps when served, sim-time stamps on a headless run) and prints the lines
of the summary. A tap that cannot work in a mode raises :class:`TapError`: one line, exit 2.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


class TapError(ValueError):
    """A tap asked for that cannot work (its option and why), reported as one line, exit 2."""


def add_telemetry_arguments(parser: argparse.ArgumentParser, tlog: bool = True, web: bool = False) -> None:
    """The telemetry taps: ``--rerun``, ``--rerun-live``, ``--rerun-rate``, ``--tlog``, ``--can``
    (and ``--web`` / ``--report`` of :mod:`sitl.cli.browser` with ``web``)."""
    tel = parser.add_argument_group("telemetry")
    tel.add_argument("--rerun", metavar="PATH.rrd", help="write a rerun recording of the run")
    tel.add_argument(
        "--rerun-live",
        nargs="?",
        const="spawn",
        metavar="URL",
        help="stream to a rerun viewer: spawn one (needs a display), or connect to URL "
        "(rerun+http://HOST:9876/proxy)",
    )
    tel.add_argument("--rerun-rate", type=float, default=50.0, metavar="HZ", help="rerun sample rate (50)")
    if tlog:
        tel.add_argument(
            "--tlog", metavar="PATH", help="MAVLink telemetry log: every frame in and out (served, "
            "wall-clock stamps), or what a ground station would have received (headless, sim-time stamps)"
        )  # fmt: skip
    tel.add_argument(
        "--can", metavar="BUS", help="DroneCAN output: virtual, virtual:NAME or socketcan:IFACE (e.g. vcan0)"
    )
    tel.add_argument("--can-node-id", type=int, default=10, metavar="N", help="DroneCAN node id (10)")
    if web:
        from sitl.cli.browser import add_report_argument, add_web_argument

        add_web_argument(tel)
        add_report_argument(tel)


def vehicle_path(path: str | None, sysid: int, vehicles: int) -> str | None:
    """A file tap's PATH for one vehicle; ``<stem>.vehicle<sysid><suffix>`` for each of several."""
    if not path or vehicles <= 1:
        return path
    p = Path(path)
    return str(p.with_name(f"{p.stem}.vehicle{sysid}{p.suffix}"))


def telemetry_taps(
    args: argparse.Namespace, index: int = 0, count: int = 1, sysid: int = 1, live: str | None = None
) -> list[Any]:
    """The rerun / DroneCAN taps of vehicle ``index`` (0-based) of ``count``. ``live``: the rerun
    recorder's live sink (default ``--rerun-live``; the web viewer's gRPC URL with ``--web``)."""
    taps: list[Any] = []
    rerun = getattr(args, "rerun", None)
    live = live if live is not None else getattr(args, "rerun_live", None)
    if rerun or live:
        if live and count > 1:
            raise TapError("--rerun-live / --web: one viewer stream per run; with --vehicles use "
                           "--rerun PATH.rrd")
        from bridges.rerun import RerunRecorder

        try:
            taps.append(RerunRecorder(vehicle_path(rerun, sysid, count), live=live, rate_hz=args.rerun_rate))
        except (ValueError, RuntimeError, OSError) as exc:
            raise TapError(str(exc)) from None
    if getattr(args, "can", None):
        from bridges.can import DroneCanNode

        try:
            taps.append(DroneCanNode(args.can, node_id=args.can_node_id + index))
        except (ValueError, RuntimeError, OSError) as exc:
            raise TapError(f"--can {args.can}: {exc}") from None
    return taps


def open_tlog(args: argparse.Namespace) -> Any:
    """``--tlog PATH``: a TlogWriter (None without the option)."""
    path = getattr(args, "tlog", None)
    if not path:
        return None
    from bridges.logs.tlog import TlogWriter

    try:
        return TlogWriter(path)
    except OSError as exc:
        raise TapError(f"--tlog {path}: {exc.strerror or exc}") from None


class SimTimeTlog:
    """A tlog writer's view stamped in simulation time (a headless run): the run's wall-clock start
    plus the simulation time, so a CI flight replays at its own pace in QGroundControl / MAVExplorer."""

    def __init__(self, writer: Any, sim: Any, start_unix_us: int | None = None) -> None:
        self.writer = writer
        self.sim = sim
        self.start_unix_us = int(time.time() * 1e6) if start_unix_us is None else start_unix_us

    def write(self, frame: bytes, timestamp_us: int | None = None) -> None:
        if timestamp_us is None:
            timestamp_us = self.start_unix_us + self.sim.time_us
        self.writer.write(frame, timestamp_us)


def close_tlog(tlog: Any) -> None:
    """Close a TlogWriter (None: nothing) and print its summary line."""
    if tlog is not None:
        tlog.close()
        print(f"tlog          {tlog.path} ({tlog.frames_written} frames)")


def print_tap_lines(taps: list[Any]) -> None:
    """One summary line per tap that wrote something (rerun file, DroneCAN node)."""
    for tap in taps:
        if getattr(tap, "path", None) is not None:
            print(f"rerun         {tap.path} ({tap.samples} samples at {tap.rate_hz:g} Hz)")
        if getattr(tap, "stats", None) is not None:
            st = tap.stats
            print(
                f"dronecan      node {tap.node_id} on {tap.bus_spec}: {st['sent_transfers']} transfers, "
                f"{st['dropped']} dropped, {st['bus_errors']} bus errors"
            )


def attach_mavlink(vehicle: Any, urls: list[str], sysid: int, tlog: Any, served: bool) -> Any:
    """Attach a MAVLink endpoint to ``vehicle`` (the embedded autopilot): on ``urls`` when
    ``served``, else link-less, its frames only into ``tlog`` stamped in sim time."""
    from bridges.mavlink.endpoint import MavlinkEndpoint

    sink = tlog if served or tlog is None else SimTimeTlog(tlog, vehicle.sim)
    endpoint = MavlinkEndpoint(vehicle.autopilot, urls=urls if served else [], sysid=sysid, tlog=sink)
    vehicle.attach_endpoint(endpoint, serve=served)
    return endpoint
