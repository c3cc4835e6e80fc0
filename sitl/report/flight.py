"""What the flight report is drawn from: the columnar log, its events, and the flight's phases.

A phase is a stretch of the flight with one flight mode (when the log has the autopilot's
``mode`` column: ``AUTO.TAKEOFF``, ``AUTO.LOITER``, ``AUTO.LAND``, ``disarmed``) or, for an
open-loop run without one, "on ground" / "in air". The energy of a phase is what the battery
delivered at its terminals between the phase's first sample and the next phase's first sample.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridges.logs.columnar import events_path, read_log

MAX_SEGMENTS = 40  # more phase changes than this: one bar per phase name (totals), not per stretch


@dataclass(frozen=True, slots=True)
class Event:
    """One event of the flight: ``time_s`` [s], ``severity`` (MAV_SEVERITY 0 emergency .. 7 debug)."""

    time_s: float
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class Phase:
    """A stretch of one flight mode: ``t0_s``..``t1_s`` [s], battery and motor energy [J] in it."""

    name: str
    t0_s: float
    t1_s: float
    energy_battery_j: float
    energy_motors_j: float

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s

    @property
    def mean_power_w(self) -> float:
        """Mean battery power over the phase [W] (NaN for an instant)."""
        return self.energy_battery_j / self.duration_s if self.duration_s > 0 else math.nan


def read_events(path: str | Path) -> list[Event]:
    """The events sidecar CSV of a log (:func:`bridges.logs.columnar.events_path`); [] when absent."""
    p = Path(path)
    if not p.is_file():
        return []
    out: list[Event] = []
    with p.open(newline="") as f:
        for row in csv.DictReader(f):
            try:
                out.append(Event(float(row["time_s"]), int(row["severity"]), row["text"]))
            except (KeyError, ValueError):
                continue  # a torn last line of a killed run: the rest is still worth showing
    return out


def load_flight(log_path: str | Path) -> tuple[dict[str, np.ndarray], list[Event]]:
    """The log's columns (``read_log``) and its events sidecar."""
    return read_log(log_path), read_events(events_path(log_path))


def merge_events(*lists: list[Event] | list[tuple[float, int, str]] | None) -> list[Event]:
    """Events from several sources in time order, duplicates (same time and text) once."""
    seen: set[tuple[float, str]] = set()
    out: list[Event] = []
    for events in lists:
        for e in events or []:
            ev = e if isinstance(e, Event) else Event(float(e[0]), int(e[1]), str(e[2]))
            key = (round(ev.time_s, 6), ev.text)
            if key not in seen:
                seen.add(key)
                out.append(ev)
    return sorted(out, key=lambda e: e.time_s)


def _phase_keys(log: dict[str, np.ndarray]) -> list[str]:
    n = len(log["time_s"])
    modes = log.get("mode")
    if modes is not None and any(str(m) for m in modes):
        armed = log.get("armed")
        keys = []
        for i in range(n):
            m = str(modes[i]) or "no mode"
            if armed is not None and not float(armed[i]) > 0.5:
                m = "disarmed"
            keys.append(m)
        return keys
    ground = log.get("on_ground")
    if ground is None:
        return ["flight"] * n
    return ["on ground" if g > 0.5 else "in air" for g in ground]


def phases(log: dict[str, np.ndarray]) -> list[Phase]:
    """The flight's phases in time order (see the module docstring); [] for an empty log."""
    t = np.asarray(log.get("time_s", []), float)
    n = len(t)
    if n == 0:
        return []
    e_bat = np.asarray(log.get("battery_energy_j", np.zeros(n)), float)
    e_mot = np.asarray(log.get("energy_motors_j", np.zeros(n)), float)
    keys = _phase_keys(log)
    starts = [0] + [i for i in range(1, n) if keys[i] != keys[i - 1]]
    out = []
    for k, a in enumerate(starts):
        b = starts[k + 1] if k + 1 < len(starts) else n - 1  # the next phase's first sample
        out.append(
            Phase(keys[a], float(t[a]), float(t[b]), float(e_bat[b] - e_bat[a]), float(e_mot[b] - e_mot[a]))
        )
    if len(out) > MAX_SEGMENTS:
        return phase_totals(out)
    return out


def phase_totals(items: list[Phase]) -> list[Phase]:
    """One phase per name: summed energies, first start, last end (in order of first appearance)."""
    acc: dict[str, list[Any]] = {}
    for p in items:
        a = acc.setdefault(p.name, [p.t0_s, p.t1_s, 0.0, 0.0, 0.0])
        a[1] = p.t1_s
        a[2] += p.energy_battery_j
        a[3] += p.energy_motors_j
        a[4] += p.duration_s
    return [Phase(name, a[0], a[0] + a[4], a[2], a[3]) for name, a in acc.items()]
