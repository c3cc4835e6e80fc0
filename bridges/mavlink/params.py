"""Parameter protocol (PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET) over a parameter store.

The store is the autopilot's :class:`~sitl.autopilot.params.ParameterStore` or anything with
``names()``, ``get(name)``, ``set(name, value)`` (raising ``ValueError`` when refused) and
``definition(name).type`` (a MAV_PARAM_TYPE). ``param_index`` is the position in ``names()``.

Rules (reference A.f, E.10):
- integers travel byte-wise in the float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE);
- every answer carries the correct ``param_count`` and ``param_index``;
- PARAM_SET is echoed with the parameter's own type and its value after the set; a PARAM_SET whose
  ``param_type`` differs from the parameter's, a NaN/inf, a non-integer for an integer parameter
  and an out-of-range value are refused: PARAM_ERROR (with the MAV_PARAM_ERROR code), then the
  unchanged value as PARAM_VALUE (what older clients wait for), then a STATUSTEXT with the reason;
- an unknown name or index gets PARAM_ERROR DOES_NOT_EXIST (no PARAM_VALUE: there is none).
"""

from __future__ import annotations

import math
from typing import Any

from bridges.mavlink import codec

MAV_PARAM_ERROR_DOES_NOT_EXIST = 1
MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE = 2
MAV_PARAM_ERROR_TYPE_MISMATCH = 5
MAV_SEVERITY_WARNING = 4


class ParamServer:
    """Serves one store. ``send(msg)`` sends to the requesting peer; ``warn(text)`` sends STATUSTEXT."""

    def __init__(self, store: Any) -> None:
        self.store = store
        self._names: list[str] = list(store.names())
        self._index = {n: i for i, n in enumerate(self._names)}

    @property
    def count(self) -> int:
        return len(self._names)

    def type_of(self, name: str) -> int:
        return int(self.store.definition(name).type)

    def value_msg(self, name: str) -> Any:
        return codec.param_value(
            name, self.store.get(name), self.type_of(name), self.count, self._index[name]
        )

    def value_msg_at(self, index: int) -> Any:
        return self.value_msg(self._names[index])

    def all_values(self) -> list[Any]:
        return [self.value_msg(n) for n in self._names]

    def _lookup(self, param_id: Any, index: int) -> str | None:
        name = codec.text_field(param_id)
        if index >= 0:
            return self._names[index] if index < len(self._names) else None
        return name if name in self._index else None

    def read(self, msg: Any) -> tuple[list[Any], str | None]:
        """Answer PARAM_REQUEST_READ: (messages, warning text or None)."""
        name = self._lookup(msg.param_id, int(msg.param_index))
        if name is None:
            wanted = codec.text_field(msg.param_id) if int(msg.param_index) < 0 else f"#{msg.param_index}"
            err = codec.param_error(
                msg.get_srcSystem(), msg.get_srcComponent(), codec.text_field(msg.param_id),
                int(msg.param_index), MAV_PARAM_ERROR_DOES_NOT_EXIST,
            )  # fmt: skip
            return [err], f"parameter {wanted} does not exist"
        return [self.value_msg(name)], None

    def set(self, msg: Any) -> tuple[list[Any], str | None]:
        """Answer PARAM_SET: (messages, warning text or None)."""
        name = codec.text_field(msg.param_id)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if name not in self._index:
            err = codec.param_error(*src, name, -1, MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return [err], f"parameter {name} does not exist"
        ptype = self.type_of(name)
        sent_type = int(msg.param_type)
        reason = None
        code = MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        if sent_type != ptype and not (codec.param_is_integer(sent_type) and codec.param_is_integer(ptype)):
            reason = f"parameter {name}: type {sent_type} refused, it is type {ptype}"
            code = MAV_PARAM_ERROR_TYPE_MISMATCH
        else:
            value = codec.param_from_wire(float(msg.param_value), sent_type)
            if not math.isfinite(value):
                reason = f"parameter {name} = {value} refused: not a finite number"
            else:
                try:
                    self.store.set(name, value)
                except (ValueError, TypeError) as exc:
                    reason = str(exc)
        if reason is None:
            return [self.value_msg(name)], None
        err = codec.param_error(*src, name, self._index[name], code)
        return [err, self.value_msg(name)], reason
