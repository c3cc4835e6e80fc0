"""ESC_INFO (290) and ESC_STATUS (291), which pymavlink 2.4.50's common dialect lacks.

Generated with ``python -m pymavlink.tools.mavgen --lang Python3 --wire-protocol 2.0`` from the
field lists of mavlink common.xml (ESC_INFO: index, time_usec, counter, count, connection_type, info,
failure_flags[4], error_count[4], temperature[4] cdegC; ESC_STATUS: index, time_usec, rpm[4],
voltage[4] V, current[4] A). The CRC extras it computed (251, 10) equal the C headers'
``MAVLINK_MSG_ID_ESC_INFO_CRC`` / ``MAVLINK_MSG_ID_ESC_STATUS_CRC``. Importing this module registers
both classes in pymavlink's ``mavlink_map`` so that they decode too (tests, MAVProxy in-process).
"""

# ruff: noqa: E501

from __future__ import annotations

import struct
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.dialects.v20.common import MAVLink_message

Dict = dict


def _name_property() -> property:
    return property(lambda self: self.msgname)


class MAVLink_esc_info_message(MAVLink_message):
    """
    ESC information.
    """

    id = 290
    msgname = "ESC_INFO"
    fieldnames = [
        "index",
        "time_usec",
        "counter",
        "count",
        "connection_type",
        "info",
        "failure_flags",
        "error_count",
        "temperature",
    ]
    ordered_fieldnames = [
        "time_usec",
        "error_count",
        "counter",
        "failure_flags",
        "temperature",
        "index",
        "count",
        "connection_type",
        "info",
    ]
    fieldtypes = [
        "uint8_t",
        "uint64_t",
        "uint16_t",
        "uint8_t",
        "uint8_t",
        "uint8_t",
        "uint16_t",
        "uint32_t",
        "int16_t",
    ]
    fielddisplays_by_name: Dict[str, str] = {}
    fieldenums_by_name: Dict[str, str] = {}
    fieldunits_by_name: Dict[str, str] = {"time_usec": "us", "temperature": "cdegC"}
    native_format = bytearray(b"<QIHHhBBBB")
    orders = [5, 0, 2, 6, 7, 8, 3, 1, 4]
    lengths = [1, 4, 1, 4, 4, 1, 1, 1, 1]
    array_lengths = [0, 4, 0, 4, 4, 0, 0, 0, 0]
    crc_extra = 251
    unpacker = struct.Struct("<Q4IH4H4hBBBB")
    instance_field = None
    instance_offset = -1

    def __init__(
        self,
        index: int,
        time_usec: int,
        counter: int,
        count: int,
        connection_type: int,
        info: int,
        failure_flags: Sequence[int],
        error_count: Sequence[int],
        temperature: Sequence[int],
    ):
        MAVLink_message.__init__(self, MAVLink_esc_info_message.id, MAVLink_esc_info_message.msgname)
        self._fieldnames = MAVLink_esc_info_message.fieldnames
        self._instance_field = MAVLink_esc_info_message.instance_field
        self._instance_offset = MAVLink_esc_info_message.instance_offset
        self.index = index
        self.time_usec = time_usec
        self.counter = counter
        self.count = count
        self.connection_type = connection_type
        self.info = info
        self.failure_flags = failure_flags
        self.error_count = error_count
        self.temperature = temperature

    def pack(self, mav: mavlink2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(
                self.time_usec,
                self.error_count[0],
                self.error_count[1],
                self.error_count[2],
                self.error_count[3],
                self.counter,
                self.failure_flags[0],
                self.failure_flags[1],
                self.failure_flags[2],
                self.failure_flags[3],
                self.temperature[0],
                self.temperature[1],
                self.temperature[2],
                self.temperature[3],
                self.index,
                self.count,
                self.connection_type,
                self.info,
            ),
            force_mavlink1=force_mavlink1,
        )


# Define name on the class for backwards compatibility (it is now msgname).
# Done with setattr to hide the class variable from mypy.
MAVLink_esc_info_message.name = _name_property()


class MAVLink_esc_status_message(MAVLink_message):
    """
    ESC status.
    """

    id = 291
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: Dict[str, str] = {}
    fieldenums_by_name: Dict[str, str] = {}
    fieldunits_by_name: Dict[str, str] = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = None
    instance_offset = -1

    def __init__(
        self,
        index: int,
        time_usec: int,
        rpm: Sequence[int],
        voltage: Sequence[float],
        current: Sequence[float],
    ):
        MAVLink_message.__init__(self, MAVLink_esc_status_message.id, MAVLink_esc_status_message.msgname)
        self._fieldnames = MAVLink_esc_status_message.fieldnames
        self._instance_field = MAVLink_esc_status_message.instance_field
        self._instance_offset = MAVLink_esc_status_message.instance_offset
        self.index = index
        self.time_usec = time_usec
        self.rpm = rpm
        self.voltage = voltage
        self.current = current

    def pack(self, mav: mavlink2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(
                self.time_usec,
                self.rpm[0],
                self.rpm[1],
                self.rpm[2],
                self.rpm[3],
                self.voltage[0],
                self.voltage[1],
                self.voltage[2],
                self.voltage[3],
                self.current[0],
                self.current[1],
                self.current[2],
                self.current[3],
                self.index,
            ),
            force_mavlink1=force_mavlink1,
        )


# Define name on the class for backwards compatibility (it is now msgname).
# Done with setattr to hide the class variable from mypy.
MAVLink_esc_status_message.name = _name_property()


def register() -> None:
    """Make pymavlink decode ESC_INFO / ESC_STATUS (idempotent)."""
    mavlink2.mavlink_map.setdefault(290, MAVLink_esc_info_message)
    mavlink2.mavlink_map.setdefault(291, MAVLink_esc_status_message)


register()
