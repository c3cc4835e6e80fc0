"""HOME_POSITION (also on GET_HOME_POSITION / REQUEST_MESSAGE 242)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "HOME_POSITION"
MSG_ID = 242
DEFAULT_RATE_HZ = 0.5


def build(t: Any) -> Any:
    home = t.home
    if home is None:
        return None
    return codec.home_position(home[0], home[1], home[2], t.home_ned_m, t.time_us)
