"""SCALED_PRESSURE: the barometer reading the autopilot received (hPa, cdegC)."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "SCALED_PRESSURE"
MSG_ID = 29
DEFAULT_RATE_HZ = 1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL


def build(t: Any) -> Any:
    s = t.hil_sensor
    if s is None:
        return None
    cdeg = max(-32768, min(32767, round(float(s.temperature) * 100.0)))
    return mavlink2.MAVLink_scaled_pressure_message(
        t.time_us // 1000, float(s.abs_pressure), float(s.diff_pressure), cdeg, 0
    )
