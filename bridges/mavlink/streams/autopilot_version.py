"""AUTOPILOT_VERSION (on REQUEST_MESSAGE 148 / REQUEST_AUTOPILOT_CAPABILITIES)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "AUTOPILOT_VERSION"
MSG_ID = 148
DEFAULT_RATE_HZ = 0


def build(t: Any) -> Any:
    return codec.autopilot_version(t.sysid, t.flight_sw_version)
