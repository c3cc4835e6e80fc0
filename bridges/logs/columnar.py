"""Columnar log of state, inputs and electrical quantities: CSV, or Parquet when pyarrow is present.

The columns are declared once in :data:`COLUMNS` as ``(name, unit, description)``; names carry
their unit as a suffix. Anything but ``.parquet`` is CSV, written and flushed a block at a time.
A ``.parquet`` path needs pyarrow; nothing is held in memory beyond one block: the blocks go, as
they come, to a journal beside the log (``<name>.parquet.partial.arrows``, an Arrow IPC stream,
flushed after each block, readable up to its last whole block if the process is killed), and
:meth:`ColumnarLog.close` copies the journal into the Parquet file in row groups of
:data:`PARQUET_ROW_GROUP_ROWS` (written to a temporary name, renamed when complete, then the
journal removed). So SIGKILL loses at most the last block (``flush_every`` rows, 2 s at the
default 100 Hz) and :func:`read_log` reads the journal of a run that never closed. Closing runs
under :func:`common.shutdown.final_flush`: a second Ctrl-C / SIGTERM during it is ignored.
:meth:`ColumnarLog.close` is idempotent and runs from ``finally`` blocks.

When something flies the vehicle (the embedded autopilot, PX4), the runner adds the optional
:data:`AUTOPILOT_COLUMNS` (armed, flight mode, position set-point) from a :class:`FlightState`
callback, and :meth:`ColumnarLog.log_event` writes events (mode changes, battery thresholds,
failsafes) to a small sidecar CSV ``<log stem>.events.csv`` with the columns :data:`EVENT_COLUMNS`.
Columns whose unit is ``"text"`` hold strings; every other column is a float64.

The runner's hot loop uses :meth:`ColumnarLog.sampler`: each sample is two fancy-index copies
from the simulation's state and output vectors into a preallocated numpy block (no GroundTruth,
no per-value Python floats); a full block gets its derived columns (time, state of charge, energy
sum) computed vectorised and is formatted in one go (``repr`` of the block's nested list, the
shortest round-trip text of every float, as :meth:`ColumnarLog.write` writes it).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.shutdown import deferred_stop, final_flush
from powertrain.thermal import KELVIN_OFFSET
from vehicle.layout import (
    A_FCELL_V,
    A_IBAT,
    A_IESC,
    A_IMOT,
    A_OCV,
    A_ON_GROUND,
    A_THROTTLE,
    A_THRUST,
    A_VBUS,
    A_VMOT,
    A_VRAIL,
    P_BAT_CAP,
    P_BAT_SOC0,
    P_T_AMB,
    X_CHARGE,
    X_DT_BAT,
    X_DT_ESC,
    X_DT_WINDING,
    X_E_LOADS,
    X_E_MOT_IN,
    X_E_TERM,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_ROTOR,
    X_VEL,
)
from vehicle.truth import GroundTruth

PARQUET_ROW_GROUP_ROWS = 65_536  # rows per Parquet row group (bounded memory when closing)
JOURNAL_SUFFIX = ".partial.arrows"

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
    ("battery_temperature_c", "degC", "battery pack temperature (thermal node)"),
    ("failed_cell_voltage_v", "V", "terminal voltage of a failed cell (vehicle/power_failures.py); 0 = none"),
)
_MOTOR_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("throttle_{k}", "-", "motor command 0..1"),
    ("rotor_speed_{k}_rad_s", "rad/s", "rotor speed"),
    ("motor_current_{k}_a", "A", "winding current"),
    ("motor_voltage_{k}_v", "V", "average terminal voltage"),
    ("esc_current_{k}_a", "A", "ESC input current"),
    ("thrust_{k}_n", "N", "rotor thrust"),
    ("energy_motor_{k}_j", "J", "electrical energy into the motor since start"),
    ("motor_temperature_{k}_c", "degC", "motor winding temperature"),
    ("esc_temperature_{k}_c", "degC", "ESC temperature"),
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


def journal_path(log_path: str | Path) -> Path:
    """The journal of a Parquet log while it is written: ``flight.parquet.partial.arrows``."""
    p = Path(log_path)
    return p.with_name(p.name + JOURNAL_SUFFIX)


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
        t.battery_temperature_c,
        t.battery_failed_cell_voltage_v,
    ]
    for values in (
        throttle,
        t.motor_speed_rad_s,
        t.motor_current_a,
        t.motor_voltage_v,
        t.esc_input_current_a,
        t.rotor_thrust_n,
        energy_per_motor_j,
        t.motor_temperature_c,
        t.esc_temperature_c,
    ):
        row.extend(float(v) for v in values)
    return row


def _r4(start: int) -> list[int]:
    return list(range(start, start + 4))


# where each of the COLUMNS comes from in the sampler: ("x" | "a", index) or a derived column
_SOURCES: tuple[tuple[str, int], ...] = (
    ("time", 0),
    *(("x", X_POS + k) for k in range(3)),
    *(("x", X_VEL + k) for k in range(3)),
    *(("x", X_QUAT + k) for k in range(4)),
    *(("x", X_OMEGA + k) for k in range(3)),
    ("ground", A_ON_GROUND),
    ("a", A_VBUS),
    ("a", A_OCV),
    ("a", A_IBAT),
    ("soc", 0),
    ("x", X_CHARGE),
    ("x", X_E_TERM),
    ("a", A_VRAIL),
    ("emot", 0),
    ("x", X_E_LOADS),
    ("x", X_DT_BAT),  # a rise above ambient: the ambient is added when formatting
    ("a", A_FCELL_V),
    *(("a", i) for i in _r4(A_THROTTLE)),
    *(("x", i) for i in _r4(X_ROTOR)),
    *(("a", i) for i in _r4(A_IMOT)),
    *(("a", i) for i in _r4(A_VMOT)),
    *(("a", i) for i in _r4(A_IESC)),
    *(("a", i) for i in _r4(A_THRUST)),
    *(("x", i) for i in _r4(X_E_MOT_IN)),
    *(("x", i) for i in _r4(X_DT_WINDING)),
    *(("x", i) for i in _r4(X_DT_ESC)),
)
_TEMPERATURE_RISES = (X_DT_BAT, *_r4(X_DT_WINDING), *_r4(X_DT_ESC))
assert len(_SOURCES) == len(COLUMNS)


class _Sampler:
    """The hot-loop task of :meth:`ColumnarLog.sampler`: copies into a block, formats it when full."""

    def __init__(self, log: ColumnarLog, sim: Any, flight_state: Any, block_rows: int) -> None:
        self.log, self.sim, self.flight_state = log, sim, flight_state
        self._x, self._aux = sim.x, sim.aux
        xi = [i for kind, i in _SOURCES if kind == "x"]
        ai = [i for kind, i in _SOURCES if kind in ("a", "ground")]
        self._xi, self._ai = np.array(xi, dtype=np.intp), np.array(ai, dtype=np.intp)
        self._nx = len(xi)
        # block column -> log column: the gathered x values, then the aux values
        order = [j for j, (kind, _) in enumerate(_SOURCES) if kind == "x"]
        order += [j for j, (kind, _) in enumerate(_SOURCES) if kind in ("a", "ground")]
        self._dest = np.array(order, dtype=np.intp)
        self._j_time = 0
        self._j_soc = next(j for j, (k, _) in enumerate(_SOURCES) if k == "soc")
        self._j_emot = next(j for j, (k, _) in enumerate(_SOURCES) if k == "emot")
        self._j_ground = next(j for j, (k, _) in enumerate(_SOURCES) if k == "ground")
        self._j_charge = next(j for j, s in enumerate(_SOURCES) if s == ("x", X_CHARGE))
        self._j_emot_k = np.array(
            [j for j, s in enumerate(_SOURCES) if s[0] == "x" and X_E_MOT_IN <= s[1] < X_E_MOT_IN + 4]
        )
        self._soc0, self._cap = float(sim.p[P_BAT_SOC0]), float(sim.p[P_BAT_CAP])
        self._j_temp = np.array(
            [j for j, s in enumerate(_SOURCES) if s[0] == "x" and s[1] in _TEMPERATURE_RISES]
        )
        self._ambient_c = float(sim.p[P_T_AMB]) - KELVIN_OFFSET
        self._rows = block_rows
        self._gx = np.empty((block_rows, len(xi)))
        self._ga = np.empty((block_rows, len(ai)))
        self._t = np.empty(block_rows, dtype=np.int64)
        self._fs = np.empty((block_rows, 4)) if flight_state is not None else None  # armed, setpoint
        self._modes: list[str] = []
        self._n = 0
        log._samplers.append(self)

    def __call__(self, time_us: int) -> None:
        i = self._n
        self._gx[i] = self._x[self._xi]
        self._ga[i] = self._aux[self._ai]
        self._t[i] = time_us
        if self._fs is not None:
            st = self.flight_state()
            if st is None:
                self._fs[i] = (0.0, math.nan, math.nan, math.nan)
                self._modes.append("")
            else:
                sp = st.setpoint_ned_m if st.setpoint_ned_m is not None else _NAN3
                self._fs[i] = (1.0 if st.armed else 0.0, sp[0], sp[1], sp[2])
                self._modes.append(st.mode)
        self._n = i + 1
        if self._n == self._rows:
            self.flush()

    def flush(self) -> None:
        """The rows sampled so far to the log: taken from the block, written and counted as one
        step (a Ctrl-C meanwhile stops the run once it is done: :func:`deferred_stop`)."""
        with deferred_stop():
            self._write_rows()

    def _write_rows(self) -> None:
        n = self._n
        if n == 0:
            return
        self._n = 0
        block = np.empty((n, len(COLUMNS)))
        block[:, self._dest] = np.hstack((self._gx[:n], self._ga[:n]))
        block[:, self._j_time] = self._t[:n] * 1e-6
        block[:, self._j_ground] = np.where(block[:, self._j_ground] > 0.5, 1.0, 0.0)
        block[:, self._j_soc] = np.clip(self._soc0 - block[:, self._j_charge] / self._cap, 0.0, 1.0)
        block[:, self._j_temp] += self._ambient_c
        e = block[:, self._j_emot_k]
        block[:, self._j_emot] = ((e[:, 0] + e[:, 1]) + e[:, 2]) + e[:, 3]
        texts: list[str] | None = None
        if self._fs is not None:
            # armed, the mode's placeholder (the text goes in when formatting), the set-point
            block = np.hstack((block, self._fs[:n, :1], np.full((n, 1), np.nan), self._fs[:n, 1:]))
            # [:n]: a Ctrl-C between a row's mode and its count leaves one mode too many
            texts, self._modes = self._modes[:n], []
        self.log.write_block(block, texts)


def _csv_text(v: str) -> str:
    if any(c in v for c in ',"\r\n'):
        return '"' + v.replace('"', '""') + '"'
    return v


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
        self._samplers: list[_Sampler] = []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self._parquet:
            try:
                import pyarrow as pa
                import pyarrow.ipc  # noqa: F401
            except ImportError as exc:
                raise RuntimeError(
                    f"{self.path}: a .parquet log needs pyarrow (pip install pyarrow); use a .csv path"
                ) from exc
            self._buffer: list[list[Any]] = []
            fields = [
                pa.field(n, pa.string() if i in self._text else pa.float64())
                for i, n in enumerate(self.column_names)
            ]
            self._schema = pa.schema(fields, metadata={f"unit:{n}": u for n, u, _ in self.columns})
            self._journal_path = journal_path(self.path)
            self._journal_file = self._journal_path.open("wb")
            self._journal = pa.ipc.new_stream(self._journal_file, self._schema)
        else:
            self._file = self.path.open("w", newline="")
            self._writer = csv.writer(self._file)
            self._writer.writerow(self.column_names)

    def write(self, row: list[Any]) -> None:
        """Append one row (values in :attr:`columns` order)."""
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        with deferred_stop():  # written and counted, or neither
            self._write_row(row)

    def _write_row(self, row: list[Any]) -> None:
        if self._parquet:
            self._buffer.append(row)
            if len(self._buffer) >= self._flush_every:
                self._journal_rows()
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

    def sampler(self, sim: Any, flight_state: Any = None, block_rows: int | None = None) -> Any:
        """The scheduler task that logs one row of ``sim`` per call (``task(time_us)``).

        ``flight_state`` (a callable returning :class:`FlightState` or None) fills the
        :data:`AUTOPILOT_COLUMNS` (the log must have been made with them). Rows are buffered in
        blocks of ``block_rows`` (default: the CSV flush period) and written when a block is full
        and on :meth:`close`.
        """
        if (flight_state is not None) != (len(self.columns) > len(COLUMNS)):
            raise ValueError(f"{self.path}: flight_state and the log's AUTOPILOT_COLUMNS go together")
        return _Sampler(self, sim, flight_state, block_rows or self._flush_every)

    def write_block(self, block: np.ndarray, texts: list[str] | None = None) -> None:
        """Append rows: ``block`` (n x len(columns)) floats, the ``text`` column from ``texts``."""
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        with deferred_stop():  # written and counted, or neither
            self._write_block(block, texts)

    def _write_block(self, block: np.ndarray, texts: list[str] | None) -> None:
        n = len(block)
        if self._parquet:
            cols: list[Any] = [block[:, i] for i in range(block.shape[1])]
            for i in self._text:
                cols[i] = list(texts) if texts is not None else [""] * n
            self._journal_batch(cols)
            self.rows_written += n
            return
        block = np.where(np.isfinite(block), block, np.nan)
        body = repr(block.tolist())[2:-2].replace(", ", ",")
        lines = body.split("],[")
        if texts is not None:
            (j,) = self._text  # the one text column, holding a NaN placeholder in the block
            quoted = [_csv_text(t) for t in texts]
            lines = [
                ",".join(parts[:j] + [q] + parts[j + 1 :])
                for parts, q in zip((ln.split(",") for ln in lines), quoted, strict=True)
            ]
        self._file.write("\r\n".join(lines) + "\r\n")
        self._file.flush()
        self.rows_written += n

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

    def _journal_batch(self, cols: list[Any]) -> None:
        """One block to the journal, flushed to the OS (a killed process keeps it)."""
        import pyarrow as pa

        arrays = [
            pa.array(c, type=pa.string() if i in self._text else pa.float64()) for i, c in enumerate(cols)
        ]
        self._journal.write_batch(pa.record_batch(arrays, schema=self._schema))
        self._journal_file.flush()

    def _journal_rows(self) -> None:
        if self._buffer:
            rows, self._buffer = self._buffer, []
            self._journal_batch([list(c) for c in zip(*rows, strict=True)])

    def close(self) -> None:
        """Flush and close; safe to call more than once (a second signal meanwhile is ignored)."""
        if self._closed:
            return
        with final_flush():
            for smp in self._samplers:
                smp.flush()
            self._closed = True
            if self._events_file is not None:
                self._events_file.close()
            if self._parquet:
                self._journal_rows()
                self._journal.close()
                self._journal_file.close()
                _journal_to_parquet(self._journal_path, self.path)
            else:
                self._file.flush()
                self._file.close()


def _journal_to_parquet(journal: Path, path: Path) -> int:
    """Copy a journal into ``path`` in row groups (bounded memory); remove the journal. Rows copied."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp = path.with_name(path.name + ".tmp")
    batches, schema = _read_journal(journal)
    rows = 0
    with pq.ParquetWriter(tmp, schema) as writer:
        group: list[Any] = []
        n = 0
        for b in batches:
            group.append(b)
            n += b.num_rows
            if n >= PARQUET_ROW_GROUP_ROWS:
                writer.write_table(pa.Table.from_batches(group, schema=schema))
                rows += n
                group, n = [], 0
        if group or rows == 0:
            writer.write_table(pa.Table.from_batches(group, schema=schema))
            rows += n
    os.replace(tmp, path)
    journal.unlink(missing_ok=True)
    return rows


def _read_journal(journal: Path) -> tuple[Any, Any]:
    """(iterator of the journal's record batches up to the last whole one, schema)."""
    import pyarrow as pa

    f = pa.OSFile(str(journal), "rb")
    reader = pa.ipc.open_stream(f)

    def batches() -> Any:
        try:
            while True:
                try:
                    yield reader.read_next_batch()
                except StopIteration:
                    return
                except (pa.ArrowInvalid, OSError):  # a block cut short by a kill: the rest is gone
                    return
        finally:
            f.close()

    return batches(), reader.schema


def recover(path: str | Path) -> int:
    """Turn the journal of a killed Parquet log into ``path``; the rows recovered (0: no journal)."""
    j = journal_path(path)
    if not j.exists():
        return 0
    return _journal_to_parquet(j, Path(path))


def read_log(path: str | Path) -> dict[str, Any]:
    """Read a columnar log back as ``{column: numpy array}`` (strings for ``text`` columns)."""
    import numpy as np

    p = Path(path)
    if p.suffix.lower() == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise RuntimeError(f"{p}: reading a .parquet log needs pyarrow (pip install pyarrow)") from exc
        if not p.exists() and journal_path(p).exists():  # a run killed before it closed its log
            batches, schema = _read_journal(journal_path(p))
            table = pa.Table.from_batches(list(batches), schema=schema)
        else:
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
