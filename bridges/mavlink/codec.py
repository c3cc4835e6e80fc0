"""The one place where the in-process message records become MAVLink 2 messages and back.

The records of :mod:`sitl.messages` carry exactly the MAVLink fields, in pymavlink's field order
and in wire units, so encoding is a positional construction and decoding a field copy. Building
and packing a pymavlink message costs microseconds: do it only where a wire exists.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.messages import BatteryStatus, HilActuatorControls, HilGps, HilSensor, HilStateQuaternion

MAVLINK_CLASSES: dict[type, type] = {
    HilSensor: mavlink2.MAVLink_hil_sensor_message,
    HilGps: mavlink2.MAVLink_hil_gps_message,
    HilStateQuaternion: mavlink2.MAVLink_hil_state_quaternion_message,
    BatteryStatus: mavlink2.MAVLink_battery_status_message,
    HilActuatorControls: mavlink2.MAVLink_hil_actuator_controls_message,
}
_FIELD_NAMES: dict[type, tuple[str, ...]] = {
    cls: tuple(f.name for f in fields(cls)) for cls in MAVLINK_CLASSES
}


def new_link(system_id: int, component_id: int) -> mavlink2.MAVLink:
    """A MAVLink 2 encoder/decoder with the given source ids and no attached file."""
    link = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    link.robust_parsing = True  # garbage between frames is skipped, not fatal
    return link


def to_mavlink(record: Any) -> Any:
    """The pymavlink message of a record from :mod:`sitl.messages`."""
    cls = MAVLINK_CLASSES[type(record)]
    return cls(*(getattr(record, name) for name in _FIELD_NAMES[type(record)]))


def encode(link: mavlink2.MAVLink, record: Any) -> bytes:
    """Pack a record as one MAVLink 2 frame with ``link``'s source ids and sequence."""
    return to_mavlink(record).pack(link)


def actuator_controls_from_mavlink(msg: Any) -> HilActuatorControls:
    """A HIL_ACTUATOR_CONTROLS pymavlink message as a record."""
    return HilActuatorControls(int(msg.time_usec), list(msg.controls), int(msg.mode), int(msg.flags))


def battery_status_from_mavlink(msg: Any) -> BatteryStatus:
    """A BATTERY_STATUS pymavlink message as a record."""
    return BatteryStatus(**{name: getattr(msg, name) for name in _FIELD_NAMES[BatteryStatus]})
