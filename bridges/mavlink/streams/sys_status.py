"""SYS_STATUS: sensor present/enabled/health bits (MAVSDK health, PREARM_CHECK when armable) and battery."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "SYS_STATUS"
MSG_ID = 1
DEFAULT_RATE_HZ = 2


def build(t: Any) -> Any:
    s = t.status
    present = enabled = t.sensors_present
    return codec.sys_status(
        present,
        enabled,
        t.sensors_health,
        s.battery_voltage_v,
        s.battery_current_a,
        s.battery_remaining_pct,
        t.load,
    )
