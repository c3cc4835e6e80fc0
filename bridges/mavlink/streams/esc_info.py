"""ESC_INFO: ESC count, online bits, failure flags (failed motors), temperature."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "ESC_INFO"
MSG_ID = 290
DEFAULT_RATE_HZ = 1


def build(t: Any) -> Any:
    return codec.esc_info(t.time_us, t.tick, t.motor_failed, t.esc_temperature_c)
