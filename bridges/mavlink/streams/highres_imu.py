"""HIGHRES_IMU: the IMU, magnetometer and barometer readings the autopilot received."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "HIGHRES_IMU"
MSG_ID = 105
DEFAULT_RATE_HZ = 10


def build(t: Any) -> Any:
    return codec.highres_imu(t.hil_sensor) if t.hil_sensor is not None else None
