"""Run a scenario end to end (headless): :func:`run_scenario`, on the one run loop of :mod:`sitl.run_loop`.

This composes the pieces; it holds no physics. Whatever flies the vehicle is a task on the
scheduler (the scenario's open-loop input, the embedded autopilot, or a backend such as PX4); the
log and the taps are closed in a ``finally`` block, so they are complete after Ctrl-C or a crash.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from bridges.logs.columnar import FlightState
from sitl.backend import Backend, apply_actuator_command, backend_task
from sitl.clock import speed_factor
from sitl.run_loop import (
    INPUT_RATE_HZ,
    PACER_RATE_HZ,
    SENSOR_RATE_HZ,
    WIND_RATE_HZ,
    OpenLoopInput,
    Progress,
    RunResult,
    Telemetry,
    Vehicle,
    run_vehicles,
)
from sitl.scenario import Scenario
from sitl.simulation import Simulation

__all__ = [
    "INPUT_RATE_HZ",
    "PACER_RATE_HZ",
    "SENSOR_RATE_HZ",
    "WIND_RATE_HZ",
    "Backend",
    "OpenLoopInput",
    "Progress",
    "RunResult",
    "Tap",
    "Telemetry",
    "apply_actuator_command",
    "backend_task",
    "run_scenario",
]


class Tap(Protocol):
    """A telemetry tap (rerun recording, DroneCAN node, ...): a scheduler task at ``rate_hz``.

    ``start`` is called once the simulation exists (open sinks and threads there), the tap is then
    called with the simulation time at its rate, and ``close`` runs in the runner's ``finally``.
    """

    name: str
    rate_hz: float

    def start(self, sim: Simulation, flight_state: Callable[[], FlightState | None] | None) -> None: ...
    def __call__(self, time_us: int) -> None: ...
    def close(self) -> None: ...


def run_scenario(
    scenario: Scenario,
    log_path: str | Path | None = None,
    clock_mode: str | None = None,
    speedup: float | None = None,
    progress: bool = True,
    extra_tasks: list[tuple[float, Callable[[int], None]]] | None = None,
    taps: Sequence[Tap] | None = None,
    flight_state: Callable[[], FlightState | None] | None = None,
    backend: Backend | None = None,
    vehicle: Any = None,
) -> RunResult:
    """Fly ``scenario`` for its duration (a headless autopilot flight ends when it is over: flew,
    landed, disarmed); returns the summary.

    ``clock_mode``/``speedup`` override the scenario's [clock]; ``log_path`` overrides [log].path.
    ``taps`` are telemetry taps (:class:`Tap`), closed in the ``finally``; ``flight_state`` reports
    the flyer's armed/mode/set-point to the log (its autopilot columns) and the taps (default: the
    flyer's own). ``backend`` (a :class:`Backend`) flies the vehicle instead of the embedded
    autopilot / open-loop input: it is started before the first tick, ticked at its ``rate_hz`` (it
    samples the sensors itself), its :meth:`~Backend.actuator_command` is applied after every tick,
    and it is stopped in the ``finally``. ``vehicle``: an already composed
    :class:`sitl.run_loop.Vehicle` of ``scenario`` (e.g. with a MAVLink endpoint attached); the
    other keywords then only set the pacing and the display.
    """
    if vehicle is None:
        flyer = backend if backend is not None else "auto"
        vehicle = Vehicle(scenario, flyer=flyer, log_path=log_path, taps=taps or (),
                          flight_state=flight_state, extra_tasks=extra_tasks or ())  # fmt: skip
    speed = speed_factor(clock_mode or scenario.clock.mode, speedup or scenario.clock.speedup)
    interrupted, wall, lateness = run_vehicles(
        [vehicle], scenario.duration_us, speed=speed, display="progress" if progress else None,
        stop_when="flight",
    )  # fmt: skip
    return vehicle.result(interrupted, wall, lateness)
