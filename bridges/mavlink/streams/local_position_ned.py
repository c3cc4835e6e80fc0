"""LOCAL_POSITION_NED: the estimate relative to home (NED)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "LOCAL_POSITION_NED"
MSG_ID = 32
DEFAULT_RATE_HZ = 10


def build(t: Any) -> Any:
    e = t.est
    return codec.local_position_ned(t.time_us, e.position_ned_m, e.velocity_ned_m_s)
