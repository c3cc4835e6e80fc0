"""SYSTEM_TIME: UNIX time of the run (wall clock at start + simulated time) and time since boot."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "SYSTEM_TIME"
MSG_ID = 2
DEFAULT_RATE_HZ = 1


def build(t: Any) -> Any:
    return codec.system_time(t.unix_us, t.time_us)
