"""MISSION_CURRENT with total and mission_state (MAVSDK mission progress)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "MISSION_CURRENT"
MSG_ID = 42
DEFAULT_RATE_HZ = 1


def build(t: Any) -> Any:
    s = t.status
    return codec.mission_current(
        s.mission_seq, s.mission_total, s.mission_state, int(s.main_mode == 4 and s.sub_mode == 4)
    )
