"""ESC_STATUS: per-motor rpm, voltage and current from the powertrain (PX4 motor order)."""

from __future__ import annotations

from typing import Any

from bridges.mavlink import codec

NAME = "ESC_STATUS"
MSG_ID = 291
DEFAULT_RATE_HZ = 5


def build(t: Any) -> Any:
    if t.truth is None:
        return None
    return codec.esc_status(t.time_us, t.motor_rpm, t.truth.motor_voltage_v, t.truth.esc_input_current_a)
