"""Whoever flies the vehicle (embedded autopilot, PX4 over TCP): the Backend protocol and its task.

docs/ARCHITECTURE.md "Backends". A backend is ticked at its ``rate_hz`` by the scheduler
(:func:`backend_task`); its actuator command, HIL_ACTUATOR_CONTROLS semantics, is applied to the
simulation after every tick.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from sitl.messages import HilActuatorControls

MAV_MODE_FLAG_SAFETY_ARMED = 128


class Backend(Protocol):
    """Whoever flies the vehicle: ticked at ``rate_hz``, its command applied after each tick."""

    rate_hz: int  # on_tick rate [Hz]; must divide the physics rate

    def start(self) -> None: ...  # open sockets here, never in __init__
    def stop(self) -> None: ...  # close, flush
    def reset(self) -> None: ...
    def on_tick(self, time_us: int, sim: Any) -> None: ...
    def actuator_command(self) -> HilActuatorControls | None: ...


def apply_actuator_command(sim: Any, cmd: HilActuatorControls) -> None:
    """HIL_ACTUATOR_CONTROLS semantics: controls[0..3] in PX4 order (the airframe order), mode & 128 armed."""
    sim.set_actuators(cmd.controls[:4], bool(cmd.mode & MAV_MODE_FLAG_SAFETY_ARMED))


def backend_task(backend: Backend, sim: Any) -> Callable[[int], None]:
    """The scheduler task of a backend: tick it, then apply its actuator command (if any yet).

    A backend with ``run_ticks(time_us, n)`` (the embedded autopilot) gets it passed on as the task's
    hot path (``sitl.scheduler``: it runs several ticks, physics included, in one compiled call).
    """

    def tick(time_us: int) -> None:
        backend.on_tick(time_us, sim)
        cmd = backend.actuator_command()
        if cmd is not None:
            apply_actuator_command(sim, cmd)

    run_ticks = getattr(backend, "run_ticks", None)
    if run_ticks is not None:
        tick.run_ticks = run_ticks  # type: ignore[attr-defined]
    return tick
