"""MAVLink 2 framing of the lockstep link's hot messages without pymavlink message objects.

Every 4 ms the bridge sends HIL_SENSOR (and HIL_GPS, HIL_STATE_QUATERNION when due). Building a
pymavlink message object and packing it costs ~16 µs, most of it object construction and a header
object; this encoder packs the same record (:mod:`sitl.messages`, fields in pymavlink's declaration
order) with pymavlink's own ``struct`` layout, CRC_EXTRA and trailing-zero truncation, and frames it
with pymavlink's C CRC (``mavcrc.mcrf4xx``): the bytes pymavlink produces (tests compare them), in a
few µs. Unlike ``msg.pack(link)``, which leaves ``link.seq`` alone, each frame takes the next
sequence number (MAVLink's rule; receivers count gaps as loss).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import fields
from operator import attrgetter
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import MAVLINK_CLASSES
from bridges.px4.frames import crc16

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
STX_V2 = 0xFD


def _flattener(record_type: type) -> Callable[[Any], Any]:
    """A function giving a record's values in wire (size-sorted) order, arrays flattened."""
    cls = MAVLINK_CLASSES[record_type]
    names = [f.name for f in fields(record_type)]
    if names != list(cls.fieldnames):
        raise TypeError(f"{record_type.__name__} fields are not {cls.__name__}'s in order")
    wire = list(cls.ordered_fieldnames)
    arrays = {n for i, n in enumerate(cls.ordered_fieldnames) if cls.array_lengths[i]}  # wire order
    get_all = attrgetter(*wire)
    if not arrays:  # one C-level getter gives them all
        return get_all
    is_array = [n in arrays for n in wire]

    def values(record: Any) -> list:
        out: list = []
        for v, arr in zip(get_all(record), is_array, strict=True):
            if arr:
                out.extend(v)
            else:
                out.append(v)
        return out

    return values


class WireEncoder:
    """Packs :mod:`sitl.messages` records as MAVLink 2 frames with ``link``'s ids and sequence."""

    def __init__(self, link: mavlink2.MAVLink) -> None:
        self.link = link
        self._plans: dict[type, tuple[int, int, Any, Callable[[Any], Any]]] = {}

    def _plan(self, record_type: type) -> tuple[int, int, Any, Callable[[Any], Any]]:
        cls = MAVLINK_CLASSES[record_type]
        plan = (cls.id, cls.crc_extra, cls.unpacker, _flattener(record_type))
        self._plans[record_type] = plan
        return plan

    def encode(self, record: Any) -> bytes:
        """One MAVLink 2 frame of ``record`` (unsigned), taking the link's next sequence number."""
        plan = self._plans.get(type(record))
        if plan is None:
            plan = self._plan(type(record))
        msgid, crc_extra, packer, values = plan
        payload = packer.pack(*values(record))
        n = len(payload)
        while n > 1 and payload[n - 1] == 0:  # MAVLink 2 truncates trailing zero bytes
            n -= 1
        link = self.link
        seq = link.seq
        link.seq = (seq + 1) & 0xFF
        ids = (link.srcSystem, link.srcComponent, msgid & 0xFFFF, msgid >> 16)
        body = _HEADER.pack(STX_V2, n, 0, 0, seq, *ids) + payload[:n]
        return body + _CRC.pack(crc16(memoryview(body)[1:], crc_extra))
