"""Protocol services beyond commands and missions: TIMESYNC, PROTOCOL_VERSION, the log transfer.

Handlers are ``fn(ctx, origin, msg)`` like those of ``handlers.py`` (which merges :data:`HANDLERS`),
commands ``fn(ctx, cmd) -> (MAV_RESULT, reason)`` like ``commands.py`` (which gets :data:`COMMANDS`).
PX4 v1.16 behaviour, from src/modules/mavlink/:

- TIMESYNC (timesync.cpp): a request (``tc1 == 0``) is answered at once with ``tc1`` = the
  vehicle's clock [ns] and ``ts1`` mirrored. The vehicle's clock is simulation time (PX4 SITL in
  lockstep runs on the simulator's time too). Responses (``tc1 != 0``) are ignored.
- MAV_CMD_REQUEST_PROTOCOL_VERSION (519; also REQUEST_MESSAGE 300): PROTOCOL_VERSION with
  version 200, min 100, max 200 (mavlink_main.cpp ``send_protocol_version``); the hashes are not
  known here and sent as zeros.
- LOG_REQUEST_LIST / LOG_REQUEST_DATA / LOG_REQUEST_END / LOG_ERASE (mavlink_log_handler.cpp):
  the logs are the endpoint's ``log_files`` (paths: ``sitl run --log`` / ``--tlog`` of this run;
  none by default), ids 1..n. With no logs the list is one LOG_ENTRY with ``num_logs`` 0 (PX4's
  empty answer, which MAVSDK reads as an empty list). LOG_DATA carries 90 bytes per message, at
  most :data:`LOG_CHUNKS_PER_TICK` per endpoint tick (the rest follows in the next ticks, so a
  large file never floods a UDP link); LOG_REQUEST_END stops a transfer. LOG_ERASE is refused
  (the run's own logs are not erased over the air): a STATUSTEXT says so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink import protocol_messages

LOG_CHUNK = 90  # [bytes] LOG_DATA.data
LOG_CHUNKS_PER_TICK = 40  # LOG_DATA per endpoint tick (50 Hz of sim time): 3.6 kB
MAV_CMD_REQUEST_PROTOCOL_VERSION = 519
MAVLINK_VERSION = 200  # PROTOCOL_VERSION.version/max_version: MAVLink 2 (100 x major)
MAVLINK_MIN_VERSION = 100


def on_timesync(ctx: Any, origin: Any, msg: Any) -> None:
    if int(msg.tc1) != 0:
        return  # a response to someone's request: PX4 uses it only for its own sync
    now_ns = int(getattr(ctx, "_time_us", 0)) * 1000
    ctx.reply(origin, mavlink2.MAVLink_timesync_message(max(1, now_ns), int(msg.ts1)))
    ctx.count("timesync")


def protocol_version_message() -> Any:
    return protocol_messages.MAVLink_protocol_version_message(
        MAVLINK_VERSION, MAVLINK_MIN_VERSION, MAVLINK_VERSION, [0] * 8, [0] * 8
    )


def request_protocol_version(ctx: Any, cmd: Any) -> tuple[int, str]:
    ctx.send_after_ack("PROTOCOL_VERSION")
    return 0, ""


# --- logs -----------------------------------------------------------------------------------------
@dataclass
class LogTransfer:
    origin: Any
    log_id: int
    path: Path
    offset: int  # next byte to send
    end: int  # one past the last byte to send


def _logs(ctx: Any) -> list[Path]:
    files = getattr(ctx, "log_files", None)
    if callable(files):
        files = files()
    return [Path(p) for p in (files or []) if Path(p).is_file()]


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def on_log_request_list(ctx: Any, origin: Any, msg: Any) -> None:
    logs = _logs(ctx)
    n = len(logs)
    if n == 0:
        ctx.reply(origin, mavlink2.MAVLink_log_entry_message(0, 0, 0, 0, 0))
        return
    start = max(1, int(msg.start))
    end = min(n, int(msg.end)) if int(msg.end) != 0xFFFF else n
    for log_id in range(start, end + 1):
        path = logs[log_id - 1]
        try:
            t_utc = int(path.stat().st_mtime)
        except OSError:
            t_utc = 0
        ctx.reply(origin, mavlink2.MAVLink_log_entry_message(log_id, n, n, t_utc, _size(path)))


def on_log_request_data(ctx: Any, origin: Any, msg: Any) -> None:
    logs = _logs(ctx)
    log_id = int(msg.id)
    if not 1 <= log_id <= len(logs):
        ctx.statustext(4, f"log {log_id} does not exist (1..{len(logs)})")
        return
    path = logs[log_id - 1]
    size = _size(path)
    ofs = int(msg.ofs)
    count = int(msg.count)
    end = size if count == 0xFFFFFFFF else min(size, ofs + count)
    ctx._log_transfer = LogTransfer(origin, log_id, path, min(ofs, size), end)
    if ofs >= size:  # past the end: one empty LOG_DATA (count 0) says so, as PX4 does
        ctx.reply(origin, mavlink2.MAVLink_log_data_message(log_id, ofs, 0, [0] * LOG_CHUNK))
        ctx._log_transfer = None
        return
    poll(ctx)


def on_log_request_end(ctx: Any, origin: Any, msg: Any) -> None:
    ctx._log_transfer = None


def on_log_erase(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.statustext(4, "LOG_ERASE refused: the run's logs are kept")


def poll(ctx: Any) -> None:
    """Send the next LOG_DATA chunks of the transfer in progress (called every endpoint tick)."""
    tr: LogTransfer | None = getattr(ctx, "_log_transfer", None)
    if tr is None:
        return
    try:
        with tr.path.open("rb") as f:
            f.seek(tr.offset)
            for _ in range(LOG_CHUNKS_PER_TICK):
                if tr.offset >= tr.end:
                    break
                data = f.read(min(LOG_CHUNK, tr.end - tr.offset))
                if not data:
                    break
                payload = list(data) + [0] * (LOG_CHUNK - len(data))
                ctx.reply(
                    tr.origin, mavlink2.MAVLink_log_data_message(tr.log_id, tr.offset, len(data), payload)
                )
                tr.offset += len(data)
    except OSError as exc:
        ctx.statustext(3, f"log {tr.log_id}: {exc.strerror or exc}")
        ctx._log_transfer = None
        return
    if tr.offset >= tr.end:
        ctx._log_transfer = None


HANDLERS: dict[str, Callable[[Any, Any, Any], None]] = {
    "TIMESYNC": on_timesync,
    "LOG_REQUEST_LIST": on_log_request_list,
    "LOG_REQUEST_DATA": on_log_request_data,
    "LOG_REQUEST_END": on_log_request_end,
    "LOG_ERASE": on_log_erase,
}
COMMANDS: dict[int, Callable[[Any, Any], tuple[int, str]]] = {
    MAV_CMD_REQUEST_PROTOCOL_VERSION: request_protocol_version,
}
