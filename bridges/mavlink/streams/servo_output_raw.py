"""SERVO_OUTPUT_RAW (port 0): the motor commands as PWM [us], 1000 + 1000 x command (PX4 order)."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "SERVO_OUTPUT_RAW"
MSG_ID = 36
DEFAULT_RATE_HZ = 1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL (SERVO_OUTPUT_RAW_0)
PWM_MIN_US, PWM_MAX_US = 1000, 2000


def build(t: Any) -> Any:
    motors = list(t.motor_commands)[:16]
    pwm = [round(PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * max(0.0, min(1.0, float(u)))) for u in motors]
    pwm += [0] * (16 - len(pwm))
    return mavlink2.MAVLink_servo_output_raw_message(t.time_us & 0xFFFFFFFF, 0, *pwm)
