"""RC_CHANNELS: the stick input as RC channels while MANUAL_CONTROL arrives (none before or once lost).

All stick input here is MAVLink (there is no RC receiver): PX4 sends RC_CHANNELS from a receiver's
``input_rc`` only, so mirroring MANUAL_CONTROL here is a stated deviation that lets a ground station
show the sticks. Channels follow PX4's default RC_MAP_* order (1 roll, 2 pitch, 3 throttle, 4 yaw)
as PWM [us]: 1500 +- 500 for x/y/r in -1000..1000, 1000..2000 for z in 0..1000; RSSI 254.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "RC_CHANNELS"
MSG_ID = 65
DEFAULT_RATE_HZ = 5  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL
UNUSED = 65535


def channels(x: float, y: float, z: float, r: float) -> list[int]:
    """PWM of channels 1..4 from MANUAL_CONTROL x (pitch), y (roll), z (thrust), r (yaw)."""

    def stick(v: float) -> int:
        return max(1000, min(2000, round(1500 + 0.5 * v)))

    return [stick(y), stick(x), max(1000, min(2000, round(1000 + z))), stick(r)]


def build(t: Any) -> Any:
    m = t.manual_control
    if m is None or getattr(getattr(t.ap, "manual", None), "rc_lost", False):
        return None
    ch = channels(m.x, m.y, m.z, m.r)
    return mavlink2.MAVLink_rc_channels_message(
        t.time_us // 1000, 4, *ch, *([UNUSED] * 14), 254
    )
