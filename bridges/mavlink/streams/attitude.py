"""ATTITUDE: Euler angles of the estimate (MAVSDK's attitude_euler reads only this)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "ATTITUDE"
MSG_ID = 30
DEFAULT_RATE_HZ = 10


def build(t: Any) -> Any:
    e = t.est
    return codec.attitude(t.time_us, e.quaternion_wxyz, e.rates_frd_rad_s)
