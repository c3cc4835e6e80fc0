"""Outbound telemetry streams: one module per message, listed once here (PX4 ``streams_list[]``).

Each module exposes ``NAME`` (the MAVLink message name), ``MSG_ID``, ``DEFAULT_RATE_HZ`` (0 = only on
request) and ``build(topics) -> message | None`` (None: nothing to send yet). Rates are in simulation
time (the messages carry sim-time stamps); only HEARTBEAT runs on the wall clock, from the endpoint's
I/O thread (``streams.heartbeat`` is its builder). Clients change rates with SET_MESSAGE_INTERVAL and
ask for one message with REQUEST_MESSAGE.
"""

from __future__ import annotations

from types import ModuleType

from bridges.mavlink.streams import (
    altitude,
    attitude,
    attitude_quaternion,
    attitude_target,
    autopilot_version,
    battery_status,
    esc_info,
    esc_status,
    estimator_status,
    extended_sys_state,
    global_position_int,
    gps_raw_int,
    heartbeat,
    highres_imu,
    home_position,
    local_position_ned,
    mission_current,
    nav_controller_output,
    odometry,
    position_target_global_int,
    position_target_local_ned,
    protocol_version,
    rc_channels,
    scaled_pressure,
    servo_output_raw,
    sys_status,
    system_time,
    vfr_hud,
    vibration,
)

STREAMS: tuple[ModuleType, ...] = (
    heartbeat,
    sys_status,
    extended_sys_state,
    home_position,
    global_position_int,
    local_position_ned,
    attitude,
    attitude_quaternion,
    gps_raw_int,
    battery_status,
    vfr_hud,
    highres_imu,
    mission_current,
    system_time,
    esc_status,
    esc_info,
    autopilot_version,
    # issue 12: PX4 v1.16's Normal-mode streams at its default rates, ODOMETRY/PROTOCOL_VERSION on request
    vibration,
    estimator_status,
    altitude,
    scaled_pressure,
    servo_output_raw,
    nav_controller_output,
    position_target_local_ned,
    position_target_global_int,
    attitude_target,
    odometry,
    rc_channels,
    protocol_version,
)
BY_ID: dict[int, ModuleType] = {m.MSG_ID: m for m in STREAMS}
