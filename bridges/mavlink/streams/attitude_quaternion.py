"""ATTITUDE_QUATERNION: (w, x, y, z) body FRD -> NED and body rates."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "ATTITUDE_QUATERNION"
MSG_ID = 31
DEFAULT_RATE_HZ = 10


def build(t: Any) -> Any:
    e = t.est
    return codec.attitude_quaternion(t.time_us, e.quaternion_wxyz, e.rates_frd_rad_s)
