"""Helpers shared by the tests that talk MAVLink to a served vehicle over UDP (pymavlink side)."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import Any


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (never the MAVLink defaults)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(
    conn: Any, type_: str, cond: Callable[[Any], bool] = lambda _m: True, timeout: float = 20.0
) -> Any:
    """The first ``type_`` message on ``conn`` for which ``cond`` holds, or None after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=type_, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


def command_long(conn: Any, cmd: int, *params: float, target_system: int = 1, timeout: float = 10.0) -> Any:
    """Send COMMAND_LONG ``cmd`` to ``target_system``/1 (params padded with 0) and wait for its ACK."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(target_system, 1, cmd, 0, *p)
    return wait_for(
        conn, "COMMAND_ACK", lambda a: a.command == cmd and a.get_srcSystem() == target_system, timeout
    )
