"""BATTERY_STATUS: the battery monitor's reading (per-cell mV, cA, mAh, %, cdegC)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "BATTERY_STATUS"
MSG_ID = 147
DEFAULT_RATE_HZ = 1


def build(t: Any) -> Any:
    return codec.to_mavlink(t.battery) if t.battery is not None else None
