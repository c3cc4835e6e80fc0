"""Runs tasks at integer divisors of the physics rate between compiled chunks of physics.

The scheduler asks the simulation to advance exactly to the next tick at which some task is due,
in one compiled call, then fires the due tasks in registration order. Rates are exact: a task's
period is an integer number of physics ticks (a rate that does not divide the physics rate is an
error), and its next firing is counted in ticks, so nothing drifts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


class Steppable(Protocol):
    time_us: int
    physics_dt_us: int

    def step(self, n: int) -> None: ...


@dataclass
class _Task:
    name: str
    period_ticks: int  # 0 = one-shot
    next_tick: int
    fn: Callable[[int], None]


class Scheduler:
    """Task scheduler over a :class:`Steppable` simulation (physics rate = 1 / physics_dt_us)."""

    def __init__(self, sim: Steppable) -> None:
        self.sim = sim
        self._tasks: list[_Task] = []

    def _tick(self) -> int:
        return self.sim.time_us // self.sim.physics_dt_us

    def every(self, rate_hz: float, fn: Callable[[int], None], name: str = "") -> None:
        """Call ``fn(time_us)`` at ``rate_hz`` [Hz], starting now; the rate must divide the physics rate."""
        dt = self.sim.physics_dt_us
        physics_rate = 1_000_000 // dt
        ticks = physics_rate / rate_hz
        if rate_hz <= 0 or abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
            raise ValueError(
                f"task {name or fn!r}: rate {rate_hz} Hz is not an integer divisor of the physics rate "
                f"{physics_rate} Hz"
            )
        self._tasks.append(_Task(name, int(round(ticks)), self._tick(), fn))

    def at(self, time_us: int, fn: Callable[[int], None], name: str = "") -> None:
        """Call ``fn(time_us)`` once when the simulation reaches ``time_us`` (rounded up to a tick)."""
        dt = self.sim.physics_dt_us
        self._tasks.append(_Task(name, 0, -(-time_us // dt), fn))

    def run_until(self, end_us: int, should_stop: Callable[[], bool] | None = None) -> None:
        """Advance the simulation to ``end_us`` [µs], firing due tasks; ``should_stop`` ends it early."""
        end_tick = end_us // self.sim.physics_dt_us
        while True:
            now = self._tick()
            for task in list(self._tasks):
                if task.next_tick <= now:
                    task.fn(self.sim.time_us)
                    if task.period_ticks:
                        task.next_tick = now + task.period_ticks
                    else:
                        self._tasks.remove(task)
            if now >= end_tick or (should_stop is not None and should_stop()):
                return
            nxt = min((t.next_tick for t in self._tasks), default=end_tick)
            self.sim.step(max(1, min(nxt, end_tick) - now))
