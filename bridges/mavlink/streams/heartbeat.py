"""HEARTBEAT (sent at 1 Hz of wall time by the endpoint's I/O thread, not by the stream scheduler)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "HEARTBEAT"
MSG_ID = 0
DEFAULT_RATE_HZ = 0


def build(t: Any) -> Any:
    s = t.status
    return codec.heartbeat(s.armed, s.main_mode, s.sub_mode, s.system_status)
