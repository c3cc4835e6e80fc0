"""VIBRATION: accelerometer vibration per axis and clipping counts (``imu_stats``)."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "VIBRATION"
MSG_ID = 241
DEFAULT_RATE_HZ = 0.1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL


def build(t: Any) -> Any:
    vx, vy, vz = t.imu_stats.take()
    c = t.imu_stats.clipping
    return mavlink2.MAVLink_vibration_message(t.time_us, vx, vy, vz, *(min(v, 0xFFFFFFFF) for v in c))
