"""Simulation clock modes and the real-time pacer (the only reader of the wall clock).

Simulation time is an integer count of microseconds owned by :class:`~sitl.simulation.Simulation`.
The pacer only decides *when in wall time* the next chunk of simulation may run:
``lockstep`` runs as fast as possible, ``realtime`` keeps sim time = wall time, ``speedup`` keeps
sim time = N x wall time. Lateness (wall time behind schedule) is recorded for percentiles.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

CLOCK_MODES = ("lockstep", "realtime", "speedup")
MAX_CATCH_UP_S = 0.25  # [s] of wall time behind schedule that the pacer makes up by running fast


def speed_factor(mode: str, speedup: float) -> float | None:
    """Sim seconds per wall second for a clock ``mode``; None = as fast as possible."""
    if mode not in CLOCK_MODES:
        raise ValueError(f"clock mode {mode!r} is not one of {CLOCK_MODES}")
    if mode == "lockstep":
        return None
    if mode == "realtime":
        return 1.0
    if not speedup > 0.0:
        raise ValueError(f"speed-up must be > 0, got {speedup}")
    return float(speedup)


@dataclass
class Pacer:
    """Holds the simulation back to ``speed`` x real time; None = never waits."""

    speed: float | None
    _wall_start: float = field(default_factory=time.perf_counter)
    _sim_start_us: int = 0
    _lateness_s: list[float] = field(default_factory=list)
    _anchored: bool = False

    def restart(self, sim_time_us: int) -> None:
        """Re-anchor the schedule at ``sim_time_us`` (after a pause or reconnect)."""
        self._wall_start = time.perf_counter()
        self._sim_start_us = sim_time_us
        self._anchored = True

    def wait(self, sim_time_us: int) -> None:
        """Sleep until the wall clock reaches the moment ``sim_time_us`` [µs] is due.

        The first call anchors the schedule: whatever ran before it (the first run's numba
        compilation, socket set-up) is neither lateness nor a reason to race to catch up.
        """
        if self.speed is None:
            return
        if not self._anchored:
            self.restart(sim_time_us)
            return
        due = self._wall_start + (sim_time_us - self._sim_start_us) * 1e-6 / self.speed
        now = time.perf_counter()
        if now < due:
            time.sleep(due - now)
            self._lateness_s.append(0.0)
        else:
            self._lateness_s.append(now - due)
            if now - due > MAX_CATCH_UP_S:
                # far behind (a first-call compilation, a stalled machine): re-anchor rather than
                # run flat out to catch up, which a ground station would see as a jump in time
                self.restart(sim_time_us)

    def lateness_percentiles_ms(self) -> dict[str, float]:
        """Lateness of the paced steps [ms]: p50, p95, p99, max (empty when unpaced)."""
        if not self._lateness_s:
            return {}
        a = np.asarray(self._lateness_s) * 1e3
        return {
            "p50": float(np.percentile(a, 50)),
            "p95": float(np.percentile(a, 95)),
            "p99": float(np.percentile(a, 99)),
            "max": float(a.max()),
        }
