"""GLOBAL_POSITION_INT: the autopilot's position estimate (AMSL and above home)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "GLOBAL_POSITION_INT"
MSG_ID = 33
DEFAULT_RATE_HZ = 10


def build(t: Any) -> Any:
    e = t.est
    return codec.global_position_int(
        t.time_us, e.lat_deg, e.lon_deg, e.alt_amsl_m, t.rel_alt_m, e.velocity_ned_m_s, t.yaw_rad
    )
