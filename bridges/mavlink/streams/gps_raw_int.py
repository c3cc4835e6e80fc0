"""GPS_RAW_INT: the GPS fix the autopilot received."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "GPS_RAW_INT"
MSG_ID = 24
DEFAULT_RATE_HZ = 5


def build(t: Any) -> Any:
    return codec.gps_raw_int(t.hil_gps) if t.hil_gps is not None else None
