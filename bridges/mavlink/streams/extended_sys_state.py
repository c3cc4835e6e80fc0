"""EXTENDED_SYS_STATE: landed state (the only source of MAVSDK's in_air)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "EXTENDED_SYS_STATE"
MSG_ID = 245
DEFAULT_RATE_HZ = 2


def build(t: Any) -> Any:
    return codec.extended_sys_state(t.status.landed_state)
