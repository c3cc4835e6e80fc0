"""Layouts of flat float64 arrays, declared once as tables.

Compiled code (numba) works on flat arrays; each layout is one table of rows ``(name, size, unit)``
in order, and the integer offsets the code indexes with are derived from it, so adding a field is
adding one row. The physics state and parameters (``vehicle/layout.py``), the sensor model's
vectors (``vehicle/sensors.py``), the array form of HIL_STATE_QUATERNION (``sitl/messages.py``) and
the autopilot's gain and controller-state vectors (``sitl/autopilot/control.py``) all use it.

    LAYOUT = Layout((("position_ned", 3, "m"), ("quaternion", 4, "-")))
    X_POS = LAYOUT["position_ned"]    # 0, a plain int (numba folds it as a constant)
    LAYOUT.size                       # 7
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

Row = tuple[str, int, str]  # (name, number of floats, unit)


def offsets(rows: Sequence[Row]) -> dict[str, tuple[int, int]]:
    """``{name: (start, size)}`` of the rows laid out in order; a repeated name is an error."""
    out: dict[str, tuple[int, int]] = {}
    start = 0
    for name, size, _unit in rows:
        if name in out:
            raise ValueError(f"duplicate layout field {name!r}")
        if size < 1:
            raise ValueError(f"layout field {name!r} has size {size}")
        out[name] = (start, size)
        start += size
    return out


class Layout:
    """A table of rows and the offsets derived from it: ``layout[name]`` is the start index,
    ``layout.span(name)`` the slice, ``layout.size`` the array length."""

    def __init__(self, rows: Sequence[Row]) -> None:
        self.rows: tuple[Row, ...] = tuple(rows)
        self.offsets = offsets(self.rows)
        self.size = sum(size for _, size, _ in self.rows)

    def __getitem__(self, name: str) -> int:
        return self.offsets[name][0]

    def span(self, name: str) -> slice:
        """The slice of ``name`` in the array."""
        start, size = self.offsets[name]
        return slice(start, start + size)

    def unit(self, name: str) -> str:
        return next(u for n, _, u in self.rows if n == name)

    def __iter__(self) -> Iterator[str]:
        return iter(self.offsets)

    def __len__(self) -> int:
        return len(self.rows)
