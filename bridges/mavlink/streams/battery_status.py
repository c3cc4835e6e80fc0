"""BATTERY_STATUS: the battery monitor's reading (per-cell mV, cA, mAh, %, cdegC) and ``time_remaining``.

``time_remaining`` [s] is the autopilot's estimate, as PX4's battery.cpp computes it: remaining
fraction x BAT1_CAPACITY [mAh] x 3.6 / current [A] (0 = unknown: no capacity, or under 0.1 A).
"""

from __future__ import annotations

import math
from typing import Any

from bridges.mavlink import codec

NAME = "BATTERY_STATUS"
MSG_ID = 147
DEFAULT_RATE_HZ = 1
MIN_CURRENT_A = 0.1  # [A] below this the remaining time is unknown (on the ground, disarmed)


def time_remaining_s(ap: Any) -> int:
    """Remaining flight time [s] from the autopilot's battery estimate (0 = unknown)."""
    battery = getattr(ap, "battery", None)
    params = getattr(ap, "params", None)
    if battery is None or params is None or "BAT1_CAPACITY" not in params:
        return 0
    cap = float(params.get("BAT1_CAPACITY"))
    rem, cur = float(battery.remaining), float(battery.current_a)
    if not (cap > 0 and math.isfinite(rem) and math.isfinite(cur) and cur >= MIN_CURRENT_A):
        return 0
    return max(0, min(2**31 - 1, round(rem * cap * 3.6 / cur)))


def build(t: Any) -> Any:
    if t.battery is None:
        return None
    msg = codec.to_mavlink(t.battery)
    msg.time_remaining = time_remaining_s(t.ap)
    return msg
