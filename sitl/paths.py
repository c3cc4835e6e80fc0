"""Flight paths: reference trajectories from the paper's library and from time/position tables.

Every path is a pure function of time [s] in the world NED frame (origin at home, z down, so
altitude = -z)::

    path.position_ned(t_s) -> np.ndarray (3,)   # [m, NED]
    path.velocity_ned(t_s) -> np.ndarray (3,)   # [m/s, NED]

A path is the reference of a study or scenario (``path_from_dict`` builds one from a TOML table)
and an offboard setpoint stream (``setpoint_stream`` yields ``(t_s, PositionSetpoint)`` at a rate).
Before its start a path holds its first point, after its end its last one (a circle never ends).

Paths (``../shared/reference/modelica-drone-library.md`` §9):

- :class:`RampPath`: the library's ``Ramp(height=5, duration=5)`` on z with x/y fixed (default
  5 m in 5 s, i.e. 1 m/s climb from the start point).
- :class:`CirclePath`: radius, period, centre, start time; :func:`library_circle_path` is the
  library's ``circlePath`` block exactly (with its 0.2 s first-order filters).
- :class:`LinePath`: from A to B at a speed or over a duration.
- :class:`TablePath`: a time/position table, linearly interpolated; :func:`load_path_csv` reads it
  from CSV (format below; a bad file raises ``ValueError`` naming the line and the column).
- :class:`FilteredPath`: any path through a first-order lag ``T dy/dt = u - y`` per axis (the
  library's ``FirstOrder`` blocks), solved exactly for piecewise-linear input on a fine grid.

CSV format
----------
A header row, then one row per sample; ``#`` starts a comment line; blank lines are ignored::

    t_s,x_m,y_m,z_m          # NED: x north, y east, z down (altitude = -z)
    t_s,x_m,y_m,up_m         # same, but the last column is altitude up (z = -up)

``t_s`` must be strictly increasing; every value a finite number. Columns are matched by name
(any order); no other columns are allowed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from common.schema import not_text

__all__ = [
    "CirclePath",
    "FilteredPath",
    "FlightPath",
    "LibraryCirclePath",
    "LinePath",
    "PositionSetpoint",
    "RampPath",
    "TablePath",
    "library_circle_path",
    "load_path_csv",
    "path_from_dict",
    "setpoint_stream",
]


@runtime_checkable
class FlightPath(Protocol):
    """A reference trajectory in NED."""

    def position_ned(self, t_s: float) -> np.ndarray: ...

    def velocity_ned(self, t_s: float) -> np.ndarray: ...


def _vec3(v: Sequence[float], name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers (NED, m), got {v!r}")
    return a


def _positive(x: float, name: str) -> float:
    x = float(x)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {x!r}")
    return x


@dataclass(frozen=True)
class PositionSetpoint:
    """One offboard setpoint: position [m, NED] and its feed-forward velocity [m/s, NED]."""

    t_s: float
    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    yaw_rad: float | None = None


def setpoint_stream(
    path: FlightPath, rate_hz: float, t_start_s: float = 0.0, t_end_s: float | None = None
) -> Iterator[tuple[float, PositionSetpoint]]:
    """Yield ``(t_s, setpoint)`` every ``1/rate_hz`` s from ``t_start_s`` to ``t_end_s`` (inclusive).

    ``t_end_s`` None = forever. Times are ``t_start_s + k / rate_hz`` (no accumulated drift).
    """
    rate = _positive(rate_hz, "rate_hz")
    k = 0
    while True:
        t = t_start_s + k / rate
        if t_end_s is not None and t > t_end_s + 1e-12:
            return
        yield t, PositionSetpoint(t, path.position_ned(t), path.velocity_ned(t))
        k += 1


# --------------------------------------------------------------------------------------------
# Ramp
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RampPath:
    """Climb ``height_m`` [m] in ``duration_s`` [s] from ``start_ned_m``, starting at ``start_time_s``.

    The paper's reference: z = Ramp(height 5, duration 5) with x, y fixed. ``direction_ned`` is the
    unit direction of travel (default straight up, (0, 0, -1)); a negative height descends.
    """

    height_m: float = 5.0
    duration_s: float = 5.0
    start_time_s: float = 0.0
    start_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction_ned: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        _positive(self.duration_s, "RampPath.duration_s")
        if not math.isfinite(self.height_m):
            raise ValueError(f"RampPath.height_m must be finite, got {self.height_m!r}")
        _vec3(self.start_ned_m, "RampPath.start_ned_m")
        d = _vec3(self.direction_ned, "RampPath.direction_ned")
        if abs(np.linalg.norm(d) - 1.0) > 1e-9:
            raise ValueError(f"RampPath.direction_ned must be a unit vector, got {self.direction_ned!r}")

    def _fraction(self, t_s: float) -> float:
        return min(max((t_s - self.start_time_s) / self.duration_s, 0.0), 1.0)

    def position_ned(self, t_s: float) -> np.ndarray:
        return np.asarray(self.start_ned_m, float) + self.height_m * self._fraction(t_s) * np.asarray(
            self.direction_ned, float
        )

    def velocity_ned(self, t_s: float) -> np.ndarray:
        moving = self.start_time_s <= t_s < self.start_time_s + self.duration_s
        rate = self.height_m / self.duration_s if moving else 0.0
        return rate * np.asarray(self.direction_ned, float)


# --------------------------------------------------------------------------------------------
# Circle
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CirclePath:
    """A horizontal circle of ``radius_m`` [m] flown once per ``period_s`` [s] around ``centre_ned_m``.

    The vehicle is at the angle ``start_angle_rad`` (from north, towards east) at ``start_time_s``
    and holds that point before; ``clockwise`` is as seen from above (north -> east -> south).
    The altitude is the centre's z.
    """

    radius_m: float = 2.0
    period_s: float = 5.0
    centre_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_time_s: float = 0.0
    start_angle_rad: float = 0.0
    clockwise: bool = True

    def __post_init__(self) -> None:
        _positive(self.radius_m, "CirclePath.radius_m")
        _positive(self.period_s, "CirclePath.period_s")
        _vec3(self.centre_ned_m, "CirclePath.centre_ned_m")

    def _angle(self, t_s: float) -> tuple[float, float]:
        omega = 2.0 * math.pi / self.period_s * (1.0 if self.clockwise else -1.0)
        tau = max(t_s - self.start_time_s, 0.0)
        return self.start_angle_rad + omega * tau, (omega if t_s >= self.start_time_s else 0.0)

    def position_ned(self, t_s: float) -> np.ndarray:
        a, _ = self._angle(t_s)
        c = np.asarray(self.centre_ned_m, float)
        return c + np.array([self.radius_m * math.cos(a), self.radius_m * math.sin(a), 0.0])

    def velocity_ned(self, t_s: float) -> np.ndarray:
        a, w = self._angle(t_s)
        return np.array([-self.radius_m * w * math.sin(a), self.radius_m * w * math.cos(a), 0.0])


@dataclass(frozen=True)
class LibraryCirclePath:
    """The library's ``circlePath`` block before its filters (§9), converted from z-up to NED.

    Library (FLU, z up): x = 0.25 + 2 sin(0.4 pi (t - 10)) for t >= 10 (else 0.25);
    y = 0.25 + Ramp(2, 3 -> 3.5 s) + [-2 + 2 cos(0.4 pi (t - 10))] for t >= 10. A circle of radius
    2 m centred at (0.25, 0.25) with a 5 s period from t = 10 s. NED: north = x, east = -y; the
    altitude is ``altitude_m`` (the block has no z output).
    """

    altitude_m: float = 0.0
    radius_m: float = 2.0
    frequency_hz: float = 0.2
    offset_m: float = 0.25
    ramp_start_s: float = 3.0
    ramp_duration_s: float = 0.5
    circle_start_s: float = 10.0

    def _flu(self, t: float) -> tuple[float, float, float, float]:
        w = 2.0 * math.pi * self.frequency_hz
        r = self.radius_m
        x, vx = self.offset_m, 0.0
        frac = min(max((t - self.ramp_start_s) / self.ramp_duration_s, 0.0), 1.0)
        y = self.offset_m + r * frac
        vy = (
            r / self.ramp_duration_s
            if self.ramp_start_s <= t < self.ramp_start_s + self.ramp_duration_s
            else 0.0
        )
        if t >= self.circle_start_s:
            tau = t - self.circle_start_s
            x += r * math.sin(w * tau)
            vx = r * w * math.cos(w * tau)
            y += -r + r * math.cos(w * tau)
            vy = -r * w * math.sin(w * tau)
        return x, y, vx, vy

    def position_ned(self, t_s: float) -> np.ndarray:
        x, y, _, _ = self._flu(t_s)
        return np.array([x, -y, -self.altitude_m])

    def velocity_ned(self, t_s: float) -> np.ndarray:
        _, _, vx, vy = self._flu(t_s)
        return np.array([vx, -vy, 0.0])


def library_circle_path(altitude_m: float = 0.0, filtered: bool = True) -> FlightPath:
    """The library's ``circlePath`` (§9) in NED; ``filtered`` adds its ``FirstOrder(T=0.2, y_start=0)``."""
    raw = LibraryCirclePath(altitude_m=altitude_m)
    return FilteredPath(raw, 0.2, initial_ned_m=(0.0, 0.0, 0.0)) if filtered else raw


# --------------------------------------------------------------------------------------------
# Straight line
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinePath:
    """From ``a_ned_m`` to ``b_ned_m`` at ``speed_m_s`` [m/s] or over ``duration_s`` [s] (give one).

    Holds A before ``start_time_s`` and B after the arrival.
    """

    a_ned_m: tuple[float, float, float]
    b_ned_m: tuple[float, float, float]
    speed_m_s: float | None = None
    duration_s: float | None = None
    start_time_s: float = 0.0

    def __post_init__(self) -> None:
        a = _vec3(self.a_ned_m, "LinePath.a_ned_m")
        b = _vec3(self.b_ned_m, "LinePath.b_ned_m")
        if (self.speed_m_s is None) == (self.duration_s is None):
            raise ValueError("LinePath: give exactly one of speed_m_s and duration_s")
        if self.speed_m_s is not None:
            _positive(self.speed_m_s, "LinePath.speed_m_s")
            object.__setattr__(self, "duration_s", float(np.linalg.norm(b - a)) / self.speed_m_s)
        else:
            _positive(self.duration_s, "LinePath.duration_s")  # type: ignore[arg-type]

    @property
    def end_time_s(self) -> float:
        return self.start_time_s + float(self.duration_s)  # type: ignore[arg-type]

    def position_ned(self, t_s: float) -> np.ndarray:
        a, b = np.asarray(self.a_ned_m, float), np.asarray(self.b_ned_m, float)
        d = float(self.duration_s)  # type: ignore[arg-type]
        frac = 1.0 if d <= 0.0 else min(max((t_s - self.start_time_s) / d, 0.0), 1.0)
        return a + frac * (b - a)

    def velocity_ned(self, t_s: float) -> np.ndarray:
        d = float(self.duration_s)  # type: ignore[arg-type]
        if d <= 0.0 or not (self.start_time_s <= t_s < self.end_time_s):
            return np.zeros(3)
        return (np.asarray(self.b_ned_m, float) - np.asarray(self.a_ned_m, float)) / d


# --------------------------------------------------------------------------------------------
# Table
# --------------------------------------------------------------------------------------------


class TablePath:
    """A time/position table [s, m NED], linearly interpolated; holds the end points outside it.

    The velocity is the slope of the segment that starts at ``t`` (zero outside the table).
    """

    def __init__(self, t_s: Sequence[float], positions_ned_m: Sequence[Sequence[float]]) -> None:
        t = np.asarray(t_s, dtype=float).reshape(-1)
        pos = np.asarray(positions_ned_m, dtype=float)
        if t.size < 1 or pos.shape != (t.size, 3):
            raise ValueError(f"TablePath: need N times and N x 3 positions, got {t.shape} and {pos.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(pos))):
            raise ValueError("TablePath: times and positions must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("TablePath: times must be strictly increasing")
        self.t_s = t
        self.positions_ned_m = pos

    def position_ned(self, t_s: float) -> np.ndarray:
        return np.array([np.interp(t_s, self.t_s, self.positions_ned_m[:, j]) for j in range(3)])

    def velocity_ned(self, t_s: float) -> np.ndarray:
        t = self.t_s
        if t.size < 2 or t_s < t[0] or t_s >= t[-1]:
            return np.zeros(3)
        k = int(np.searchsorted(t, t_s, side="right")) - 1
        return (self.positions_ned_m[k + 1] - self.positions_ned_m[k]) / (t[k + 1] - t[k])


_CSV_FRAMES = {
    ("t_s", "x_m", "y_m", "z_m"): 1.0,  # NED, z down
    ("t_s", "x_m", "y_m", "up_m"): -1.0,  # last column is altitude, z = -up
}


def load_path_csv(source: str | Path) -> TablePath:
    """Read a time/position table (format in the module docstring) into a :class:`TablePath`.

    Raises ``ValueError`` ``"<file> line <n>, column <name>: <problem>"`` for the first problem.
    """
    p = Path(source)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{p}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{p}: {not_text(e)}") from None
    return parse_path_csv(text, label=p.name)


def parse_path_csv(text: str, label: str = "<csv>") -> TablePath:
    """Parse CSV text (see :func:`load_path_csv`); ``label`` names the source in errors."""
    header: list[str] | None = None
    order: list[int] = []
    z_sign = 1.0
    times: list[float] = []
    rows: list[list[float]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = [f.strip() for f in next(csv.reader([line]))]
        if header is None:
            names = tuple(fields)
            match = next((cols for cols in _CSV_FRAMES if sorted(cols) == sorted(names)), None)
            if match is None:
                for col, name in enumerate(fields, start=1):
                    if not any(name in cols for cols in _CSV_FRAMES):
                        raise ValueError(
                            f"{label} line {lineno}, column {col} ({name!r}): unknown column name "
                            "(expected header t_s,x_m,y_m,z_m [NED] or t_s,x_m,y_m,up_m [altitude up])"
                        )
                raise ValueError(
                    f"{label} line {lineno}: header {','.join(names)!r} must be t_s,x_m,y_m,z_m (NED) "
                    "or t_s,x_m,y_m,up_m (altitude up), each column once"
                )
            header = list(fields)
            order = [header.index(c) for c in match]
            z_sign = _CSV_FRAMES[match]
            continue
        if len(fields) != len(header):
            raise ValueError(
                f"{label} line {lineno}, column {min(len(fields), len(header)) + 1}: expected "
                f"{len(header)} values ({','.join(header)}), got {len(fields)}"
            )
        values = []
        for idx in order:
            raw = fields[idx]
            try:
                v = float(raw)
            except ValueError:
                raise ValueError(
                    f"{label} line {lineno}, column {header[idx]}: {raw!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise ValueError(f"{label} line {lineno}, column {header[idx]}: {raw!r} is not finite")
            values.append(v)
        t, x, y, z = values
        if times and t <= times[-1]:
            raise ValueError(
                f"{label} line {lineno}, column t_s: time {t:g} s is not after the previous row's "
                f"{times[-1]:g} s (times must be strictly increasing)"
            )
        times.append(t)
        rows.append([x, y, z_sign * z])
    if header is None:
        raise ValueError(f"{label} line 1: empty file (expected a header t_s,x_m,y_m,z_m)")
    if not rows:
        raise ValueError(f"{label} line {len(text.splitlines()) + 1}: no data rows after the header")
    return TablePath(times, rows)


# --------------------------------------------------------------------------------------------
# First-order filter
# --------------------------------------------------------------------------------------------


class FilteredPath:
    """``inner`` through the library's ``FirstOrder(T = tau_s)`` on each axis: ``T dy/dt = u - y``.

    ``y(0) = initial_ned_m`` (the library's ``y_start = 0``) or the inner path's start point if None.
    The filter is solved exactly for a piecewise-linear input on a grid of ``tau_s / 50`` (at most
    1 ms) from t = 0, extended on demand, and interpolated; the velocity is ``(u - y) / T`` exactly.
    Times before 0 return the initial value.
    """

    def __init__(self, inner: FlightPath, tau_s: float, initial_ned_m: Sequence[float] | None = None) -> None:
        self.inner = inner
        self.tau_s = _positive(tau_s, "FilteredPath.tau_s")
        y0 = inner.position_ned(0.0) if initial_ned_m is None else _vec3(initial_ned_m, "initial_ned_m")
        self._h = min(self.tau_s / 50.0, 1e-3)
        self._y = [np.asarray(y0, float)]
        self._u_prev = np.asarray(inner.position_ned(0.0), float)
        a = math.exp(-self._h / self.tau_s)
        # exact response of T y' = u - y to u linear over [0, h]: y1 = a y0 + b0 u0 + b1 u1
        r = self.tau_s / self._h
        self._a = a
        self._b1 = 1.0 - r * (1.0 - a)
        self._b0 = 1.0 - a - self._b1

    def _extend(self, k: int) -> None:
        while len(self._y) <= k:
            n = len(self._y)
            u1 = np.asarray(self.inner.position_ned(n * self._h), float)
            self._y.append(self._a * self._y[-1] + self._b0 * self._u_prev + self._b1 * u1)
            self._u_prev = u1

    def position_ned(self, t_s: float) -> np.ndarray:
        if t_s <= 0.0:
            return self._y[0].copy()
        s = t_s / self._h
        k = int(s)
        self._extend(k + 1)
        w = s - k
        return (1.0 - w) * self._y[k] + w * self._y[k + 1]

    def velocity_ned(self, t_s: float) -> np.ndarray:
        return (
            np.asarray(self.inner.position_ned(max(t_s, 0.0)), float) - self.position_ned(t_s)
        ) / self.tau_s


# --------------------------------------------------------------------------------------------
# From a configuration table (scenario TOML)
# --------------------------------------------------------------------------------------------

_KINDS: dict[str, tuple[str, ...]] = {
    "ramp": ("height_m", "duration_s", "start_time_s", "start_ned_m", "direction_ned"),
    "circle": ("radius_m", "period_s", "centre_ned_m", "start_time_s", "start_angle_rad", "clockwise"),
    "library_circle": ("altitude_m",),
    "line": ("a_ned_m", "b_ned_m", "speed_m_s", "duration_s", "start_time_s"),
    "csv": ("file",),
}


def path_from_dict(table: Mapping[str, Any], base_dir: str | Path | None = None) -> FlightPath:
    """A path from a table such as ``{kind = "ramp", height_m = 5.0, duration_s = 5.0}``.

    ``kind`` is one of ramp, circle, library_circle, line, csv (``file`` relative to ``base_dir``);
    the other keys are the constructor arguments of that path; ``filter_tau_s`` wraps it in a
    :class:`FilteredPath`. Unknown keys raise ``ValueError``.
    """
    t = dict(table)
    kind = t.pop("kind", None)
    if kind not in _KINDS:
        raise ValueError(f"path kind {kind!r} is not one of {', '.join(_KINDS)}")
    tau = t.pop("filter_tau_s", None)
    unknown = sorted(set(t) - set(_KINDS[kind]))
    if unknown:
        raise ValueError(
            f"path kind {kind!r}: unknown key(s) {', '.join(unknown)} (known: {', '.join(_KINDS[kind])})"
        )
    for k, v in list(t.items()):
        if isinstance(v, list):
            t[k] = tuple(v)
    path: FlightPath
    if kind == "ramp":
        path = RampPath(**t)
    elif kind == "circle":
        path = CirclePath(**t)
    elif kind == "library_circle":
        path = LibraryCirclePath(**t)
    elif kind == "line":
        path = LinePath(**t)
    else:
        f = Path(str(t["file"]))
        path = load_path_csv(f if f.is_absolute() or base_dir is None else Path(base_dir) / f)
    return FilteredPath(path, float(tau)) if tau is not None else path
