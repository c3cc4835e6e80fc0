"""PROTOCOL_VERSION (on REQUEST_MESSAGE 300 / MAV_CMD_REQUEST_PROTOCOL_VERSION): MAVLink 2."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import protocol

NAME = "PROTOCOL_VERSION"
MSG_ID = 300
DEFAULT_RATE_HZ = 0


def build(t: Any) -> Any:
    return protocol.protocol_version_message()
