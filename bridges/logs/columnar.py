"""Columnar log of state, inputs and electrical quantities: CSV, or Parquet when pyarrow is present.

The columns are declared once in :data:`COLUMNS` as ``(name, unit, description)``; names carry
their unit as a suffix. A ``.parquet`` path needs pyarrow (rows are buffered and written on
close); anything else is CSV, written and flushed as it goes. :meth:`ColumnarLog.close` is
idempotent and runs from ``finally`` blocks, so a log survives Ctrl-C and crashes.
"""

from __future__ import annotations

import csv
import math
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
    """Writes rows of :data:`COLUMNS` to ``path`` (CSV, or Parquet for a ``.parquet`` path)."""

    def __init__(self, path: str | Path, flush_every: int = 200) -> None:
        self.path = Path(path)
        self.rows_written = 0
        self._closed = False
        self._parquet = self.path.suffix.lower() == ".parquet"
        self._flush_every = flush_every
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self._parquet:
            try:
                import pyarrow  # noqa: F401
            except ImportError as exc:
                raise RuntimeError(
                    f"{self.path}: a .parquet log needs pyarrow (pip install pyarrow); use a .csv path"
                ) from exc
            self._buffer: list[list[float]] = []
        else:
            self._file = self.path.open("w", newline="")
            self._writer = csv.writer(self._file)
            self._writer.writerow(COLUMN_NAMES)

    def write(self, row: list[float]) -> None:
        """Append one row (values in :data:`COLUMNS` order)."""
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        if self._parquet:
            self._buffer.append(row)
        else:
            self._writer.writerow([repr(v) if math.isfinite(v) else "nan" for v in row])
            if self.rows_written % self._flush_every == 0:
                self._file.flush()
        self.rows_written += 1

    def close(self) -> None:
        """Flush and close; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        if self._parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq

            cols = list(zip(*self._buffer, strict=True)) if self._buffer else [[] for _ in COLUMN_NAMES]
            table = pa.table(
                {name: pa.array(col, type=pa.float64()) for name, col in zip(COLUMN_NAMES, cols, strict=True)}
            )
            meta = {f"unit:{n}": u for n, u, _ in COLUMNS}
            table = table.replace_schema_metadata(meta)
            pq.write_table(table, self.path)
        else:
            self._file.flush()
            self._file.close()
