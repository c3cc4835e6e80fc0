"""VFR_HUD: air/ground speed, heading, throttle, AMSL altitude, climb rate."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "VFR_HUD"
MSG_ID = 74
DEFAULT_RATE_HZ = 4


def build(t: Any) -> Any:
    e = t.est
    vn, ve, vd = e.velocity_ned_m_s
    return codec.vfr_hud(t.airspeed_m_s, (vn * vn + ve * ve) ** 0.5, t.yaw_rad, t.throttle, e.alt_amsl_m, -vd)
