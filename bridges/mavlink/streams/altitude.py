"""ALTITUDE: barometric (monotonic), AMSL, local, above home; no terrain or range sensor (NaN)."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "ALTITUDE"
MSG_ID = 141
DEFAULT_RATE_HZ = 1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL


def build(t: Any) -> Any:
    e = t.est
    if not getattr(e, "valid", False):
        return None
    s = t.hil_sensor
    baro = float(s.pressure_alt) if s is not None and math.isfinite(s.pressure_alt) else e.alt_amsl_m
    local = -float(e.position_ned_m[2])
    return mavlink2.MAVLink_altitude_message(
        t.time_us, baro, e.alt_amsl_m, local, t.rel_alt_m, math.nan, math.nan
    )
