"""Runs tasks at integer divisors of the physics rate between compiled chunks of physics.

The scheduler asks the simulation to advance exactly to the next tick at which some task is due,
in one compiled call, then fires the due tasks in registration order. Rates are exact: a task's
period is an integer number of physics ticks (a rate that does not divide the physics rate is an
error), and its next firing is counted in ticks, so nothing drifts.

Hot tasks: a periodic task whose function has a ``run_ticks(time_us, n) -> int`` attribute (the
embedded autopilot's backend task, see ``sitl.runner.backend_task``) may run its own firings: when it
is the first task due at the next tick where any is due, the scheduler asks it for up to ``n``
firings in a row from that tick (``time_us``), as many as fit before the next firing of any other
task (and the end). ``run_ticks`` must do exactly what the physics steps up to ``time_us`` (the
simulation may still be behind it: nothing else is due in between) and then ``n`` calls of the
function with the physics steps between them would do, advancing the simulation itself, and may
stop early (it returns how many it did; the scheduler then fires the task normally, after advancing
the simulation to ``time_us`` if ``run_ticks`` did not). So the other tasks keep their rates and
order; ``should_stop`` is evaluated after each firing of the other tasks and after each such run (a
condition on the vehicle state alone is seen at that granularity).

Quiet tasks: a later-registered periodic task whose function has ``quiet() -> rows | None`` does not
end a hot run when firing it would change nothing. ``quiet()`` returns None when its next firing may
act, else the rows (``("x" | "aux", index, offset, threshold)``, possibly none) under which it stays
a no-op: as long as ``sim.<array>[index] - offset > threshold`` holds for none of them at its tick
(the state after the hot task's firing there, as it would see it). The hot task checks the rows at
those ticks in its compiled loop (:class:`Watch`), asks ``quiet()`` again after any Python of its
own, and stops at the first tick where a row trips; the tasks due there then fire as usual. A
``should_stop`` with a ``quiet()`` of its own (its rows checked at every such tick; None: it would
stop) lets the run go past them too; one without keeps the runs as short as before. So a flight
monitor that only watches the altitude costs nothing until the altitude moves, and the flight is
the same flight (``tests/test_quiet_tasks.py``). ``Scheduler.watch_quiet = False`` turns it off.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

# the arrays a quiet task's rows read (sitl.embedded.control_ticks checks them)
W_X, W_AUX, W_ALWAYS = 0, 1, 2
_W_ARRAYS = {"x": W_X, "aux": W_AUX}


class Steppable(Protocol):
    time_us: int
    physics_dt_us: int

    def step(self, n: int) -> None: ...


@dataclass(slots=True)
class _Task:
    name: str
    period_ticks: int  # 0 = one-shot
    next_tick: int
    fn: Callable[[int], None]
    run_ticks: Callable[..., int] | None = None  # hot task: runs n firings itself
    quiet: Callable[[], Any] | None = None  # quiet task: rows under which its firing is a no-op


class Watch:
    """The quiet tasks a hot run goes past: ``next_us`` / ``period_us`` [µs] (int64, per task; the
    hot task moves ``next_us`` on past each quiet tick) and ``rows`` (float64 (m, 5): task, array,
    index, offset, threshold; ``W_ALWAYS``: it fires at its next tick) from their ``quiet()`` and
    the stop condition's, rebuilt by :meth:`refresh`."""

    def __init__(self, tasks: Sequence[_Task], stop: Callable[[], Any] | None, dt_us: int) -> None:
        self.tasks = list(tasks)
        self.stop = stop
        self.next_us = np.array([t.next_tick * dt_us for t in tasks], dtype=np.int64)
        self.period_us = np.array([t.period_ticks * dt_us for t in tasks], dtype=np.int64)
        self.rows = np.zeros((0, 5))
        self._asked: list[Any] | None = None  # what the tasks answered for the rows in force
        self.refresh()

    def refresh(self) -> None:
        """Ask every task (and the stop condition) again: after anything changed in Python."""
        asked = [self.stop() if self.stop is not None else ()]
        for task in self.tasks:
            assert task.quiet is not None
            asked.append(task.quiet())
        if asked == self._asked:
            return  # the same answers: the same rows
        self._asked = asked
        stop_rows = asked[0]
        rows: list[tuple[float, float, float, float, float]] = []
        for k, mine in enumerate(asked[1:]):
            if mine is None or stop_rows is None:
                rows.append((k, W_ALWAYS, 0.0, 0.0, 0.0))
                continue
            for name, index, offset, threshold in (*mine, *stop_rows):
                rows.append((k, _W_ARRAYS[name], index, float(offset), float(threshold)))
        self.rows = np.array(rows, dtype=np.float64).reshape(-1, 5)


class Scheduler:
    """Task scheduler over a :class:`Steppable` simulation (physics rate = 1 / physics_dt_us)."""

    watch_quiet = True  # False: quiet tasks end hot runs like any other (the flight is the same)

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
        self._tasks.append(_Task(name, int(round(ticks)), self._tick(), fn, getattr(fn, "run_ticks", None),
                                 getattr(fn, "quiet", None)))  # fmt: skip

    def at(self, time_us: int, fn: Callable[[int], None], name: str = "") -> None:
        """Call ``fn(time_us)`` once when the simulation reaches ``time_us`` (rounded up to a tick)."""
        dt = self.sim.physics_dt_us
        self._tasks.append(_Task(name, 0, -(-time_us // dt), fn))

    def run_until(self, end_us: int, should_stop: Callable[[], bool] | None = None) -> None:
        """Advance the simulation to ``end_us`` [µs], firing due tasks; ``should_stop`` ends it early."""
        sim = self.sim
        dt = sim.physics_dt_us
        end_tick = end_us // dt
        tasks = self._tasks
        now = sim.time_us // dt
        stop_quiet = None if should_stop is None else getattr(should_stop, "quiet", None)
        watch = self.watch_quiet and (should_stop is None or stop_quiet is not None)
        now = self._advance(now, now, end_tick, watch, stop_quiet)
        while True:
            for task in tuple(tasks):
                if task.next_tick <= now:
                    task.fn(sim.time_us)
                    if task.period_ticks:
                        task.next_tick = now + task.period_ticks
                    else:
                        tasks.remove(task)
            if now >= end_tick or (should_stop is not None and should_stop()):
                return
            nxt = min([t.next_tick for t in tasks], default=end_tick)
            now = self._advance(now, max(now + 1, min(nxt, end_tick)), end_tick, watch, stop_quiet)

    def _advance(
        self,
        now: int,
        due: int,
        end_tick: int,
        watch: bool = False,
        stop_quiet: Callable[[], Any] | None = None,
    ) -> int:
        """From tick ``now`` to ``due`` (the next tick where a task may be due); returns the tick then.

        If the first task due at ``due`` is hot, it runs its firings from there (its ``run_ticks``
        advances the simulation to ``due`` first): at ``due + k * period`` before any earlier-registered
        task is due and up to the next firing of a later-registered task (it fires first at a shared
        tick) or the end; with ``watch``, past the later tasks that are quiet (module docstring) and
        fire at its own ticks. Otherwise the simulation is advanced to ``due``.
        """
        sim = self.sim
        hot = None
        before = after = end_tick
        watched: list[_Task] = []
        for task in self._tasks:
            if hot is None:
                if task.next_tick <= due:
                    if task.run_ticks is None or task.period_ticks == 0:
                        break
                    hot = task
                elif task.next_tick <= before:
                    before = task.next_tick - 1
            elif task.next_tick < after:
                if (
                    watch
                    and task.quiet is not None
                    and task.period_ticks
                    and task.period_ticks % hot.period_ticks == 0
                    and (task.next_tick - due) % hot.period_ticks == 0
                ):
                    watched.append(task)  # a quiet candidate at the hot task's ticks
                else:
                    after = task.next_tick
        last = before if before < after else after
        if hot is not None and last >= due:
            dt = sim.physics_dt_us
            n = (last - due) // hot.period_ticks + 1
            w = None
            if watched:
                w = Watch([t for t in watched if t.next_tick <= last], stop_quiet, dt)
            done = hot.run_ticks(due * dt, n, w) if w is not None and w.tasks else hot.run_ticks(due * dt, n)
            now = sim.time_us // dt
            if done:
                hot.next_tick = due + done * hot.period_ticks  # all n, or up to a tick not done
                if w is not None:
                    for k, task in enumerate(w.tasks):
                        task.next_tick = int(w.next_us[k]) // dt
                return now
        if due > now:
            sim.step(due - now)
        return due
