"""PROTOCOL_VERSION (300), which pymavlink 2.4.50's dialects lack, in the layout mavgen generates.

Fields of mavlink common.xml: version, min_version, max_version (uint16: 100 x the MAVLink major
version), spec_version_hash and library_version_hash (uint8[8]). The CRC extra 217, computed with
mavgen's algorithm (``x25crc`` over the message name and the wire-ordered field types and names),
equals the C headers' ``MAVLINK_MSG_ID_PROTOCOL_VERSION_CRC``. Importing this module registers the
class in pymavlink's ``mavlink_map`` so that it decodes too.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.dialects.v20.common import MAVLink_message


class MAVLink_protocol_version_message(MAVLink_message):  # noqa: N801  (pymavlink's naming)
    """Version and capability of the protocol version in use."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = [
        "version",
        "min_version",
        "max_version",
        "spec_version_hash",
        "library_version_hash",
    ]
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(
        self,
        version: int,
        min_version: int,
        max_version: int,
        spec_version_hash: Sequence[int],
        library_version_hash: Sequence[int],
    ):
        MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = spec_version_hash
        self.library_version_hash = library_version_hash

    def pack(self, mav: mavlink2.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.version,
            self.min_version,
            self.max_version,
            *self.spec_version_hash,
            *self.library_version_hash,
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


MAVLink_protocol_version_message.name = property(lambda self: self.msgname)  # type: ignore[attr-defined]


def register() -> None:
    """Make pymavlink decode PROTOCOL_VERSION (idempotent)."""
    mavlink2.mavlink_map.setdefault(300, MAVLink_protocol_version_message)


register()
