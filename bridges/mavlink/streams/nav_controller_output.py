"""NAV_CONTROLLER_OUTPUT: attitude set-point [deg], bearings to the set-point, distance and errors."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "NAV_CONTROLLER_OUTPUT"
MSG_ID = 62
DEFAULT_RATE_HZ = 1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL


def _euler_deg(q: Any) -> tuple[float, float, float]:
    w, x, y, z = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def build(t: Any) -> Any:
    sp, e = t.setpoint, t.est
    if sp is None or not getattr(e, "valid", False):
        return None
    q, _thrust = t.attitude_setpoint
    roll, pitch, _ = _euler_deg(q)
    here = e.position_ned_m
    dn, de = float(sp.pos[0]) - here[0], float(sp.pos[1]) - here[1]
    dist = math.hypot(dn, de) if math.isfinite(dn) and math.isfinite(de) else 0.0
    target = math.degrees(math.atan2(de, dn)) if dist > 0.0 else math.degrees(float(sp.yaw) or 0.0)
    alt_err = here[2] - float(sp.pos[2]) if math.isfinite(float(sp.pos[2])) else 0.0  # + = below target
    yaw_sp = float(sp.yaw) if math.isfinite(float(sp.yaw)) else t.yaw_rad
    return mavlink2.MAVLink_nav_controller_output_message(
        roll, pitch, round(math.degrees(yaw_sp)) % 360, round(target) % 360, min(65535, round(dist)),
        alt_err, 0.0, 0.0,
    )  # fmt: skip
