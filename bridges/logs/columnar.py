"""Columnar log of state, inputs and electrical quantities: CSV, or Parquet when pyarrow is present.

The columns are declared once in :data:`COLUMNS` as ``(name, unit, description)``; names carry
their unit as a suffix. A ``.parquet`` path needs pyarrow (rows are buffered and written on
close); anything else is CSV, written and flushed as it goes. :meth:`ColumnarLog.close` is
idempotent and runs from ``finally`` blocks, so a log survives Ctrl-C and crashes.

When something flies the vehicle (the embedded autopilot, PX4), the runner adds the optional
:data:`AUTOPILOT_COLUMNS` (armed, flight mode, position set-point) from a :class:`FlightState`
callback, and :meth:`ColumnarLog.log_event` writes events (mode changes, battery thresholds,
failsafes) to a small sidecar CSV ``<log stem>.events.csv`` with the columns :data:`EVENT_COLUMNS`.
Columns whose unit is ``"text"`` hold strings; every other column is a float64.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vehicle.truth import GroundTruth

# (name, unit, description); per-motor columns are expanded to _0.._3 (PX4 order)
_BASE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("time_s", "s", "simulation time"),
    ("x_m", "m", "north of home"),
    ("y_m", "m", "east of home"),
    ("z_m", "m", "down from home (altitude = -z)"),
    ("vx_m_s", "m/s", "velocity north"),
    ("vy_m_s", "m/s", "velocity east"),
    ("vz_m_s", "m/s", "velocity down"),
    ("qw", "-", "attitude quaternion w (body FRD -> NED)"),
    ("qx", "-", "attitude quaternion x"),
    ("qy", "-", "attitude quaternion y"),
    ("qz", "-", "attitude quaternion z"),
    ("p_rad_s", "rad/s", "roll rate"),
    ("q_rad_s", "rad/s", "pitch rate"),
    ("r_rad_s", "rad/s", "yaw rate"),
    ("on_ground", "bool", "resting on the ground"),
    ("bus_voltage_v", "V", "battery terminal / DC bus voltage"),
    ("battery_ocv_v", "V", "battery open-circuit voltage"),
    ("battery_current_a", "A", "battery current, discharge positive"),
    ("battery_soc", "-", "state of charge 0..1"),
    ("battery_charge_drawn_c", "C", "charge drawn since start"),
    ("battery_energy_j", "J", "energy delivered at the terminals since start"),
    ("rail_voltage_v", "V", "avionics rail (DC/DC output)"),
    ("energy_motors_j", "J", "electrical energy into all motors since start"),
    ("energy_loads_j", "J", "energy into the avionics loads since start"),
)
_MOTOR_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("throttle_{k}", "-", "motor command 0..1"),
    ("rotor_speed_{k}_rad_s", "rad/s", "rotor speed"),
    ("motor_current_{k}_a", "A", "winding current"),
    ("motor_voltage_{k}_v", "V", "average terminal voltage"),
    ("esc_current_{k}_a", "A", "ESC input current"),
    ("thrust_{k}_n", "N", "rotor thrust"),
    ("energy_motor_{k}_j", "J", "electrical energy into the motor since start"),
)


def _expand() -> tuple[tuple[str, str, str], ...]:
    cols = list(_BASE_COLUMNS)
    for template, unit, desc in _MOTOR_COLUMNS:
        cols.extend((template.format(k=k), unit, f"{desc}, motor {k}") for k in range(4))
    return tuple(cols)


COLUMNS: tuple[tuple[str, str, str], ...] = _expand()
COLUMN_NAMES: tuple[str, ...] = tuple(c[0] for c in COLUMNS)

# optional columns, present when an autopilot (or another flyer) reports its state
AUTOPILOT_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("armed", "bool", "the flyer's arming state"),
    ("mode", "text", "flight mode name (e.g. POSCTL, AUTO.MISSION)"),
    ("setpoint_x_m", "m", "position set-point north of home (NaN when none)"),
    ("setpoint_y_m", "m", "position set-point east of home (NaN when none)"),
    ("setpoint_z_m", "m", "position set-point down from home (NaN when none)"),
)
# the events sidecar CSV
EVENT_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("time_s", "s", "simulation time"),
    ("severity", "-", "MAV_SEVERITY 0 emergency .. 7 debug"),
    ("text", "text", "what happened"),
)
_NAN3 = (math.nan, math.nan, math.nan)


@dataclass(slots=True)
class FlightState:
    """What the flyer of the vehicle reports to the logs and taps at one instant."""

    armed: bool
    mode: str
    setpoint_ned_m: tuple[float, float, float] | None = None  # [m, NED] position set-point


def flight_values(state: FlightState | None) -> list[Any]:
    """The :data:`AUTOPILOT_COLUMNS` values of ``state`` (``None``: disarmed, no mode, no set-point)."""
    if state is None:
        return [0.0, "", *_NAN3]
    sp = state.setpoint_ned_m if state.setpoint_ned_m is not None else _NAN3
    return [1.0 if state.armed else 0.0, state.mode, float(sp[0]), float(sp[1]), float(sp[2])]


def events_path(log_path: str | Path) -> Path:
    """The events sidecar of a log: ``flight.csv`` -> ``flight.events.csv``."""
    p = Path(log_path)
    return p.with_name(p.stem + ".events.csv")


def row_from_truth(
    truth: GroundTruth, throttle: Any, energy_per_motor_j: Any, energy_loads_j: float
) -> list[float]:
    """One log row in :data:`COLUMNS` order."""
    t = truth
    row: list[float] = [
        t.time_us * 1e-6,
        *t.position_ned_m.tolist(),
        *t.velocity_ned_m_s.tolist(),
        *t.quaternion_wxyz.tolist(),
        *t.angular_velocity_frd_rad_s.tolist(),
        1.0 if t.on_ground else 0.0,
        t.battery_voltage_v,
        t.battery_open_circuit_v,
        t.battery_current_a,
        t.battery_soc,
        t.battery_charge_drawn_c,
        t.battery_energy_drawn_j,
        t.rail_voltage_v,
        float(sum(energy_per_motor_j)),
        energy_loads_j,
    ]
    for values in (
        throttle,
        t.motor_speed_rad_s,
        t.motor_current_a,
        t.motor_voltage_v,
        t.esc_input_current_a,
        t.rotor_thrust_n,
        energy_per_motor_j,
    ):
        row.extend(float(v) for v in values)
    return row


class ColumnarLog:
    """Writes rows of :data:`COLUMNS` (+ ``extra_columns``) to ``path`` (CSV, or Parquet for ``.parquet``)."""

    def __init__(
        self,
        path: str | Path,
        flush_every: int = 200,
        extra_columns: tuple[tuple[str, str, str], ...] = (),
    ) -> None:
        self.path = Path(path)
        self.rows_written = 0
        self.events_written = 0
        self.columns: tuple[tuple[str, str, str], ...] = COLUMNS + tuple(extra_columns)
        self.column_names: tuple[str, ...] = tuple(c[0] for c in self.columns)
        self._text = frozenset(i for i, c in enumerate(self.columns) if c[1] == "text")
        self._closed = False
        self._parquet = self.path.suffix.lower() == ".parquet"
        self._flush_every = flush_every
        self._events_file: Any = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self._parquet:
            try:
                import pyarrow  # noqa: F401
            except ImportError as exc:
                raise RuntimeError(
                    f"{self.path}: a .parquet log needs pyarrow (pip install pyarrow); use a .csv path"
                ) from exc
            self._buffer: list[list[Any]] = []
        else:
            self._file = self.path.open("w", newline="")
            self._writer = csv.writer(self._file)
            self._writer.writerow(self.column_names)

    def write(self, row: list[Any]) -> None:
        """Append one row (values in :attr:`columns` order)."""
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        if self._parquet:
            self._buffer.append(row)
        else:
            if self._text:
                self._writer.writerow(
                    [
                        v if i in self._text else (repr(v) if math.isfinite(v) else "nan")
                        for i, v in enumerate(row)
                    ]
                )
            else:
                self._writer.writerow([repr(v) if math.isfinite(v) else "nan" for v in row])
            if self.rows_written % self._flush_every == 0:
                self._file.flush()
        self.rows_written += 1

    def log_event(self, time_us: int, text: str, severity: int = 6) -> None:
        """Append an event to the sidecar :func:`events_path` CSV (created on the first event)."""
        if self._closed:
            return
        if self._events_file is None:
            self._events_file = events_path(self.path).open("w", newline="")
            self._events_writer = csv.writer(self._events_file)
            self._events_writer.writerow([c[0] for c in EVENT_COLUMNS])
        self._events_writer.writerow([repr(time_us * 1e-6), int(severity), text])
        self._events_file.flush()
        self.events_written += 1

    def close(self) -> None:
        """Flush and close; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        if self._events_file is not None:
            self._events_file.close()
        if self._parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq

            names = self.column_names
            cols = list(zip(*self._buffer, strict=True)) if self._buffer else [[] for _ in names]
            table = pa.table(
                {
                    name: pa.array(col, type=pa.string() if i in self._text else pa.float64())
                    for i, (name, col) in enumerate(zip(names, cols, strict=True))
                }
            )
            meta = {f"unit:{n}": u for n, u, _ in self.columns}
            table = table.replace_schema_metadata(meta)
            pq.write_table(table, self.path)
        else:
            self._file.flush()
            self._file.close()


def read_log(path: str | Path) -> dict[str, Any]:
    """Read a columnar log back as ``{column: numpy array}`` (strings for ``text`` columns)."""
    import numpy as np

    p = Path(path)
    if p.suffix.lower() == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise RuntimeError(f"{p}: reading a .parquet log needs pyarrow (pip install pyarrow)") from exc
        table = pq.read_table(p)
        return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    with p.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    units = {n: u for n, u, _ in COLUMNS + AUTOPILOT_COLUMNS}
    out: dict[str, Any] = {}
    for j, name in enumerate(header):
        col = [r[j] for r in rows]
        out[name] = np.array(col, dtype=object if units.get(name) == "text" else float)
    return out
