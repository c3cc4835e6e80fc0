"""Run a scenario end to end: simulation, scheduler, pacing, open-loop input, logging, summary.

This composes the pieces; it holds no physics. Whatever flies the vehicle is a task on the
scheduler (here the scenario's open-loop input; the autopilot and the bridges plug in the same
way). The log is closed in a ``finally`` block, so it is complete after Ctrl-C or a crash.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import bridges.fmi  # noqa: F401  (fills the core hooks for imported FMUs: battery, load checks)
from bridges.logs.columnar import AUTOPILOT_COLUMNS, ColumnarLog, FlightState
from sitl.backend import Backend, apply_actuator_command, backend_task
from sitl.clock import Pacer, speed_factor
from sitl.embedded import EmbeddedAutopilotBackend, autopilot_enabled
from sitl.scenario import Scenario
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation
from vehicle.layout import X_CURRENT, X_ROTOR

__all__ = ["Backend", "RunResult", "Tap", "apply_actuator_command", "backend_task", "run_scenario"]

INPUT_RATE_HZ = 100  # open-loop input and hover-trim update
WIND_RATE_HZ = 50
SENSOR_RATE_HZ = 250  # sensors are sampled at the IMU rate (they feed the autopilot)
PACER_RATE_HZ = 250


@dataclass
class RunResult:
    """What a run produced: the simulation summary plus wall-clock figures."""

    summary: dict[str, Any]
    wall_s: float
    interrupted: bool = False
    lateness_ms: dict[str, float] = field(default_factory=dict)
    log_path: Path | None = None
    log_rows: int = 0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.summary["sim_time_s"] / self.wall_s if self.wall_s > 0 else float("inf")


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


class Telemetry:
    """Fan-out of events to the columnar log and every tap that has ``log_event``.

    The flyer's integration calls ``telemetry.log_event(time_us, text, severity)`` for each event
    (mode change, battery threshold, failsafe; severity is a MAV_SEVERITY, 6 = INFO).
    """

    def __init__(self, sinks: Sequence[Any]) -> None:
        self.sinks = [s for s in sinks if s is not None and hasattr(s, "log_event")]

    def log_event(self, time_us: int, text: str, severity: int = 6) -> None:
        for sink in self.sinks:
            sink.log_event(time_us, text, severity)


class OpenLoopInput:
    """The scenario's open-loop motor input: a hover trim, a command schedule, or nothing."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.cfg = sim.scenario.input
        self._index = -1

    def prime(self) -> None:
        """Start an airborne hover with the rotors already at the hover point (no initial drop)."""
        sim = self.sim
        if self.cfg.mode == "hover" and not sim.scenario.initial.on_ground and self.cfg.armed:
            hp = sim.hover()
            sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
            sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a if sim.choice.motor != "ideal" else 0.0

    def __call__(self, time_us: int) -> None:
        sim = self.sim
        if self.cfg.mode == "hover":
            # a feed-forward trim (no feedback on the pose): thrust = weight at today's pack voltage
            sim.set_actuators([sim.hover().throttle] * 4, self.cfg.armed)
        elif self.cfg.mode == "schedule":
            sched = self.cfg.schedule
            while self._index + 1 < len(sched) and sched[self._index + 1][0] <= time_us:
                self._index += 1
            throttle = sched[self._index][1] if self._index >= 0 else (0.0, 0.0, 0.0, 0.0)
            sim.set_actuators(throttle, self.cfg.armed)
        else:
            sim.set_actuators((0.0, 0.0, 0.0, 0.0), self.cfg.armed)


class FlightEnd:
    """Ends a headless autopilot run once its flight is over: it flew, then landed and disarmed.

    Only for a backend that exposes the embedded autopilot (``backend.autopilot``); the scenario's
    duration stays the cap. A run that never takes off runs to its duration.
    """

    RATE_HZ = 10
    _IN_AIR = (2, 3, 4)  # MAV_LANDED_STATE IN_AIR, TAKEOFF, LANDING

    def __init__(self, backend: Any) -> None:
        self._autopilot = getattr(backend, "autopilot", None)
        self.watching = self._autopilot is not None
        self._flew = False
        self._over = False

    def __call__(self, _time_us: int) -> None:
        st = self._autopilot.status
        if st.armed and st.landed_state in self._IN_AIR:
            self._flew = True
        elif self._flew and not st.armed:
            self._over = True

    def is_over(self) -> bool:
        return self._over


class Progress:
    """A one-line progress bar on stderr, shown only once a run has taken 2 s of wall time."""

    def __init__(self, end_us: int, enabled: bool = True) -> None:
        self.end_us = end_us
        self.enabled = enabled and end_us > 0
        self._t0 = time.perf_counter()
        self._shown = False

    def __call__(self, time_us: int) -> None:
        if not self.enabled:
            return
        wall = time.perf_counter() - self._t0
        if wall < 2.0:
            return
        frac = min(1.0, time_us / self.end_us)
        bar = "#" * int(30 * frac)
        rtf = time_us * 1e-6 / wall if wall > 0 else 0.0
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f} %  sim {time_us * 1e-6:8.1f} s  {rtf:7.1f}x ")
        sys.stderr.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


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
) -> RunResult:
    """Fly ``scenario`` with its open-loop input for its duration; returns the summary.

    ``clock_mode``/``speedup`` override the scenario's [clock]; ``log_path`` overrides [log].path.
    ``taps`` are telemetry taps (:class:`Tap`), closed in the ``finally``; ``flight_state`` reports
    the flyer's armed/mode/set-point to the log (its :data:`AUTOPILOT_COLUMNS`) and the taps.
    ``backend`` (a :class:`Backend`) flies the vehicle instead of the open-loop input: it is started
    before the first tick, ticked at its ``rate_hz`` (it samples the sensors itself), its
    :meth:`~Backend.actuator_command` is applied after every tick, and it is stopped in the ``finally``.
    """
    sim = Simulation(scenario)
    if flight_state is None and backend is not None and callable(getattr(backend, "flight_state", None)):
        flight_state = backend.flight_state  # e.g. the PX4 bridge: armed, link state
    if backend is None and scenario.controller.fmu:  # a controller FMU flies it (bridges/fmi)
        from bridges.fmi.import_controller import FmuControllerBackend

        backend = FmuControllerBackend(scenario)
    if backend is None and autopilot_enabled(scenario):  # a non-empty [autopilot] table: embedded autopilot
        backend = EmbeddedAutopilotBackend(sim)
    sched = Scheduler(sim)
    pacer = Pacer(speed_factor(clock_mode or scenario.clock.mode, speedup or scenario.clock.speedup))
    end_us = scenario.duration_us
    bar = Progress(end_us, enabled=progress)
    path = log_path if log_path is not None else scenario.log.path
    log = ColumnarLog(path, extra_columns=AUTOPILOT_COLUMNS if flight_state else ()) if path else None
    taps = list(taps or [])
    telemetry = Telemetry([log, *taps])  # the flyer's integration calls log_event
    if backend is not None and hasattr(backend, "telemetry"):
        backend.telemetry = telemetry  # a backend with events of its own (the PX4 bridge)

    pl = scenario.payload
    if pl.mass_kg > 0.0:
        sched.at(round(pl.attach_s * 1e6), lambda _t: sim.set_payload(True), "payload attach")
        if pl.release_s is not None:
            sched.at(round(pl.release_s * 1e6), lambda _t: sim.set_payload(False), "payload release")
    open_loop = OpenLoopInput(sim)
    if pl.mass_kg > 0.0 and pl.attach_s == 0.0:
        sim.set_payload(True)
    if backend is None:
        open_loop.prime()
        sched.every(INPUT_RATE_HZ, open_loop, "open-loop input")
    else:
        sched.every(backend.rate_hz, backend_task(backend, sim), "backend")
    sched.every(WIND_RATE_HZ, lambda _t: sim.update_wind(1.0 / WIND_RATE_HZ), "wind")
    if backend is None:  # a backend samples the sensors itself (once per tick: the flags are per sample)
        sched.every(SENSOR_RATE_HZ, lambda _t: sim.sample_sensors(), "sensors")
    if log is not None:  # copies into numpy blocks, formatted a block at a time (bench/taps.py)
        sched.every(scenario.log.rate_hz, log.sampler(sim, flight_state), "log")
    for rate, fn in extra_tasks or []:
        sched.every(rate, fn)
    for tap in taps:
        tap.start(sim, flight_state)
        sched.every(tap.rate_hz, tap, tap.name)
    if pacer.speed is not None:
        sched.every(PACER_RATE_HZ, pacer.wait, "pacer")
    sched.every(10, bar, "progress")
    flight_over = FlightEnd(backend)
    if flight_over.watching:
        sched.every(FlightEnd.RATE_HZ, flight_over, "flight end")

    interrupted = False
    t0 = time.perf_counter()
    try:
        if backend is not None:
            backend.start()
        sched.run_until(end_us, flight_over.is_over if flight_over.watching else None)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        bar.close()
        if backend is not None:
            backend.stop()
        if log is not None:
            log.close()
        for tap in taps:
            try:
                tap.close()
            except Exception as exc:  # one broken sink must not hide the others or the summary
                print(f"sitl: closing {tap.name}: {exc}", file=sys.stderr)
    return RunResult(
        summary=sim.summary(),
        wall_s=wall,
        interrupted=interrupted,
        lateness_ms=pacer.lateness_percentiles_ms(),
        log_path=Path(path) if path else None,
        log_rows=log.rows_written if log is not None else 0,
    )
