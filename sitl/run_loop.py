"""The one run loop: every command and backend composes its run here.

A :class:`Vehicle` is one simulation with whoever flies it (the embedded autopilot, a backend such
as PX4, or the scenario's open-loop input), the standard tasks (wind, payload events, sensors for
an open-loop run), the columnar log, the telemetry taps, the flight monitor and the bridges that
attach to it (the MAVLink endpoint). The vehicle samples its sensors once per tick (the embedded
backend does it in its tick) and the bridges read the latest records at their own service rate
(:meth:`sitl.embedded.EmbeddedAutopilotBackend.latest_records`), so the compiled hot path
(``run_ticks``) runs between two service points of the endpoint, served or not.

:func:`run_vehicles` runs one or more vehicles (stepped in turn, 20 ms at a time, when there are
several) with one pacer, one display (progress bar or live status line) and one stop rule, and
closes everything in its ``finally``: logs and taps are complete after Ctrl-C or a crash.
``sitl run`` (served and headless, embedded or PX4, ``--vehicles N``), ``sitl fly``,
``sitl endurance``, :func:`sitl.runner.run_scenario` and
:class:`ServedVehicle` are all built on these two.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import bridges.fmi  # noqa: F401  (fills the core hooks for imported FMUs: battery, load checks)
from bridges.logs.columnar import AUTOPILOT_COLUMNS, ColumnarLog, FlightState
from sitl.autopilot.types import MODE_NAMES, MissionPlan
from sitl.backend import Backend, backend_task
from sitl.clock import Pacer
from sitl.embedded import EmbeddedAutopilotBackend, autopilot_enabled
from sitl.monitor import MONITOR_RATE_HZ, FlightMonitor
from sitl.scenario import Scenario
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation
from vehicle.layout import A_IESC, X_CURRENT, X_ROTOR

ESC_REPORT_RATE_HZ = 50  # [Hz] ESC telemetry to the failure detector, as the endpoint's service rate

INPUT_RATE_HZ = 100  # open-loop input and hover-trim update
WIND_RATE_HZ = 50
SENSOR_RATE_HZ = 250  # an open-loop run samples the sensors at the IMU rate (the taps read them)
PACER_RATE_HZ = 250  # headless paced runs
SERVED_PACER_RATE_HZ = 50  # served: the endpoint's service rate (nothing is seen between two)
STATUS_RATE_HZ = 2
PROGRESS_RATE_HZ = 10
MULTI_VEHICLE_SLICE_US = 20_000  # several vehicles are stepped in turn, this much sim time each
SERVE_DURATION_S = 3600.0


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


def autopilot_flight_state(ap: Any) -> Callable[[], FlightState]:
    """What the embedded autopilot ``ap`` reports to a log and the taps: armed, mode name, position
    set-point."""

    def state() -> FlightState:
        sp = ap.setpoint.pos
        return FlightState(bool(ap.armed), MODE_NAMES.get(ap.mode, str(ap.mode)),
                           (float(sp[0]), float(sp[1]), float(sp[2])))  # fmt: skip

    return state


class Vehicle:
    """One simulated vehicle composed for a run (see the module docstring).

    ``flyer``: ``"auto"`` (the embedded autopilot when the scenario has an ``[autopilot]`` table,
    else the open-loop input), ``"embedded"`` (always the embedded autopilot: a served vehicle), or a
    :class:`~sitl.backend.Backend` (PX4). ``script``: the ``[autopilot]`` table the embedded autopilot
    flies (default the scenario's); ``mission`` (a :class:`~sitl.autopilot.types.MissionPlan`) /
    ``auto_start``: a mission file flown on its own. ``log_path`` (None: the scenario's [log].path),
    ``taps``, ``flight_state`` (the log's autopilot columns; default from the flyer) and ``extra_tasks``
    ((rate, fn) pairs) as in :func:`sitl.runner.run_scenario`. ``sim``: the simulation of ``scenario``
    to compose (default a new one; the paper study passes one whose parameters it has set to the
    library's choices).
    """

    def __init__(
        self,
        scenario: Scenario,
        flyer: str | Backend = "auto",
        script: dict[str, Any] | None = None,
        mission: MissionPlan | None = None,
        auto_start: bool = False,
        log_path: str | Path | None = None,
        taps: Sequence[Any] = (),
        flight_state: Callable[[], FlightState | None] | None = None,
        extra_tasks: Sequence[tuple[float, Callable[[int], None]]] = (),
        sim: Simulation | None = None,
    ) -> None:
        self.scenario = scenario
        self.sim = sim = sim if sim is not None else Simulation(scenario)
        self.backend: Any = None
        self.embedded: EmbeddedAutopilotBackend | None = None
        if flyer == "auto" and scenario.controller.fmu:  # a controller FMU flies it (bridges/fmi)
            from bridges.fmi.import_controller import FmuControllerBackend

            flyer = FmuControllerBackend(scenario)
        if isinstance(flyer, str):
            if flyer == "embedded" or (flyer == "auto" and autopilot_enabled(scenario)):
                table = script if script is not None else (scenario.autopilot if autopilot_enabled(scenario)
                                                           else {})  # fmt: skip
                estimator = (scenario.autopilot or {}).get("estimator")
                if estimator is not None and "estimator" not in table:  # a script of its own, the
                    table = {**table, "estimator": estimator}  # scenario's estimator ("ekf" | "truth")
                self.embedded = EmbeddedAutopilotBackend(
                    sim, table=table, mission=mission, auto_start=auto_start
                )
                self.backend = self.embedded
        else:
            self.backend = flyer
        self.autopilot = self.embedded.autopilot if self.embedded is not None else None
        self.monitor = FlightMonitor(self.autopilot, sim) if self.autopilot is not None else None
        if flight_state is None and self.backend is not None:
            own = getattr(self.backend, "flight_state", None)
            if callable(own):
                flight_state = own  # e.g. the PX4 bridge: armed, link state
            elif self.autopilot is not None:
                flight_state = autopilot_flight_state(self.autopilot)
        self.flight_state = flight_state
        path = log_path if log_path is not None else scenario.log.path
        self.log_path = Path(path) if path else None
        self.taps = list(taps)
        self.extra_tasks = list(extra_tasks)
        self.bridges: list[Any] = []  # attached: start(), task(time_us) at rate_hz, stop()
        self.log: ColumnarLog | None = None
        self.sched = Scheduler(sim)
        self._composed = False

    # --- attaching bridges
    def attach_endpoint(self, endpoint: Any, serve: bool = True) -> None:
        """Attach a MAVLink endpoint to the embedded autopilot: it is ticked at its service rate with
        the latest sensor records, and gets the autopilot's events as STATUSTEXT. ``serve`` False: no
        links and no I/O thread (its frames go only to its tlog; heartbeats at 1 Hz of sim time)."""
        if self.embedded is None:
            raise ValueError("the MAVLink endpoint serves the embedded autopilot only")
        from bridges.mavlink.endpoint import ON_TICK_RATE_HZ

        backend = self.embedded
        endpoint.sim = self.sim
        backend.event_sinks.append(lambda _t, sev, text: endpoint.statustext(sev, text))
        bridge = _EndpointBridge(endpoint, backend, self.sim, ON_TICK_RATE_HZ, serve)
        backend.tick_bridges.append(bridge)
        self.bridges.append(bridge)

    @property
    def endpoint(self) -> Any:
        """The first attached MAVLink endpoint (None without one)."""
        for b in self.bridges:
            if isinstance(b, _EndpointBridge):
                return b.endpoint
        return None

    # --- composing the scheduler
    def compose(self) -> None:
        """Register the tasks in their order (idempotent). The log file is opened here."""
        if self._composed:
            return
        self._composed = True
        sim, sched, scenario, backend = self.sim, self.sched, self.scenario, self.backend
        if self.log_path is not None:
            extra = AUTOPILOT_COLUMNS if self.flight_state else ()
            self.log = ColumnarLog(self.log_path, extra_columns=extra)
        telemetry = Telemetry([self.log, *self.taps])  # the flyer's integration calls log_event
        if backend is not None and hasattr(backend, "telemetry"):
            backend.telemetry = telemetry  # a backend with events of its own (the PX4 bridge)
        if self.embedded is not None and telemetry.sinks:
            self.embedded.event_sinks.append(lambda t, sev, text: telemetry.log_event(t, text, sev))
        pl = scenario.payload
        if pl.mass_kg > 0.0:
            sched.at(round(pl.attach_s * 1e6), lambda _t: sim.set_payload(True), "payload attach")
            if pl.release_s is not None:
                sched.at(round(pl.release_s * 1e6), lambda _t: sim.set_payload(False), "payload release")
            if pl.attach_s == 0.0:
                sim.set_payload(True)
        for event in scenario.failures:  # [[failures]]: power-system failures at their times
            ap = self.embedded.autopilot if self.embedded is not None else None
            sched.at(event.time_us, _failure_task(sim, event, telemetry, ap), f"failure {event.kind}")
        if backend is None:
            open_loop = OpenLoopInput(sim)
            open_loop.prime()
            sched.every(INPUT_RATE_HZ, open_loop, "open-loop input")
        else:
            sched.every(backend.rate_hz, backend_task(backend, sim), "backend")
        if self.monitor is not None:
            # before the bridges: what a ground station is told (landed), the monitor has seen first,
            # so a client that stops the run on it (Ctrl-C right after) finds it in the summary
            sched.every(MONITOR_RATE_HZ, self.monitor, "flight monitor")
        for bridge in self.bridges:
            sched.every(bridge.rate_hz, bridge, bridge.name)
        if scenario.failures and self.embedded is not None and self.endpoint is None:
            # the ESC telemetry the endpoint's bridge reports when served: the motor failure
            # detector must see a browned-out ESC of a headless run too (only with failures: a
            # healthy run keeps its task list, and its speed)
            sched.every(ESC_REPORT_RATE_HZ, _esc_report_task(self.embedded.autopilot, sim), "ESC telemetry")
        if scenario.wind.gust_std_m_s > 0.0:  # a steady wind is set once (Simulation), no task to redo it
            sched.every(WIND_RATE_HZ, lambda _t: sim.update_wind(1.0 / WIND_RATE_HZ), "wind")
        if backend is None:  # a backend samples the sensors itself (once per tick: the flags are per sample)
            sched.every(SENSOR_RATE_HZ, lambda _t: sim.sample_sensors(), "sensors")
        if self.log is not None:  # copies into numpy blocks, formatted a block at a time (bench/taps.py)
            sched.every(scenario.log.rate_hz, self.log.sampler(sim, self.flight_state), "log")
        for rate, fn in self.extra_tasks:
            sched.every(rate, fn)
        for tap in self.taps:
            tap.start(sim, self.flight_state)
            sched.every(tap.rate_hz, tap, tap.name)

    # --- life cycle
    def start(self) -> None:
        """Start the flyer (its sockets), then the bridges (the MAVLink links: the first heartbeat)."""
        if self.backend is not None:
            self.backend.start()
        for bridge in self.bridges:
            bridge.start()

    def stop(self) -> None:
        """Stop the bridges and the flyer; close the log and the taps (each error reported, none raised)."""
        for bridge in self.bridges:
            _safely(bridge.stop, bridge.name)
        if self.backend is not None:
            _safely(self.backend.stop, "backend")
        if self.log is not None:
            _safely(self.log.close, "log")
        for tap in self.taps:
            _safely(tap.close, tap.name)

    def summary(self) -> dict[str, Any]:
        """``Simulation.summary()`` plus the flight monitor's figures (when the autopilot flies)."""
        out = self.sim.summary()
        if self.monitor is not None:
            out.update(self.monitor.figures(self.sim.time_us))
        return out

    def result(self, interrupted: bool, wall_s: float, lateness_ms: dict[str, float]) -> RunResult:
        """The :class:`RunResult` of this vehicle after :func:`run_vehicles`."""
        return RunResult(summary=self.summary(), wall_s=wall_s, interrupted=interrupted,
                         lateness_ms=lateness_ms, log_path=self.log_path,
                         log_rows=self.log.rows_written if self.log is not None else 0)  # fmt: skip

    def flight_over(self) -> bool:
        return self.monitor is not None and self.monitor.is_over()


def _esc_report_task(autopilot: Any, sim: Simulation) -> Callable[[int], None]:
    """ESC input currents [A] to the autopilot's motor failure detector (``Autopilot.esc_report``)."""

    def report(_time_us: int) -> None:
        autopilot.esc_report([float(a) for a in sim.aux[A_IESC : A_IESC + 4]])

    return report


def _failure_task(sim: Simulation, event: Any, telemetry: Telemetry, autopilot: Any) -> Callable[[int], None]:
    """The scheduler task of one [[failures]] row: inject it and log it as an event (severity 2): with
    the embedded autopilot's own events (the log, every client's STATUSTEXT), else to the log."""

    def inject(time_us: int) -> None:
        what = sim.inject_power_failure(event.kind, event.target, event.magnitude, event.duration_s)
        text = f"failure injected: {what}"
        if autopilot is not None:
            autopilot.note_event(2, text)
        else:
            telemetry.log_event(time_us, text, 2)

    return inject


def _safely(fn: Callable[[], Any], name: str) -> None:
    try:
        fn()
    except Exception as exc:  # one broken sink must not hide the others or the summary
        print(f"sitl: closing {name}: {exc}", file=sys.stderr)


class _EndpointBridge:
    """The MAVLink endpoint attached to a vehicle: a scheduler task at the endpoint's service rate."""

    name = "mavlink endpoint"

    def __init__(self, endpoint: Any, backend: EmbeddedAutopilotBackend, sim: Any, rate_hz: int,
                 serve: bool) -> None:  # fmt: skip
        self.endpoint = endpoint
        self.backend = backend
        self.sim = sim
        self.rate_hz = rate_hz
        self.serve = serve
        self._next_heartbeat_us = 0

    def start(self) -> None:
        if self.serve:
            self.endpoint.start()

    def stop(self) -> None:
        if self.serve:
            self.endpoint.stop()

    def wants_ticks(self) -> bool:
        """A client asked for a stream above the endpoint's rate: every control tick is needed."""
        return self.endpoint.has_fast_streams()

    def control_tick(self, time_us: int) -> None:
        """At every control tick of the plain path: the streams above the endpoint's rate."""
        if self.endpoint.has_fast_streams():
            self.endpoint.feed(*self.backend.latest_records())
            self.endpoint.fast_streams(time_us)

    def __call__(self, time_us: int) -> None:
        ep = self.endpoint
        esc_report = getattr(self.backend.autopilot, "esc_report", None)  # ESC telemetry at 50 Hz:
        if esc_report is not None:  # the failure detector of MAV_CMD_INJECT_FAILURE (served vehicles)
            esc_report([float(a) for a in self.sim.truth().esc_input_current_a])
        ep.feed(*self.backend.latest_records())
        ep.on_tick(time_us, self.sim)
        if not self.serve and time_us >= self._next_heartbeat_us:
            # no I/O thread: the 1 Hz heartbeat a ground station would have got, in sim time
            self._next_heartbeat_us = time_us + 1_000_000
            ep.send_heartbeat()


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


def status_line(vehicle: Vehicle) -> str:
    """The live status of a served vehicle: time, mode, armed, altitude, battery V / A / %."""
    sim = vehicle.sim
    t = sim.truth()
    # rounded as shown, then + 0.0: a vehicle standing at z = +0.0 (or 1 cm below 0) read "alt -0.0 m"
    alt_m = round(-t.position_ned_m[2], 1) + 0.0
    ap = vehicle.autopilot
    if ap is None:
        return f"t {sim.time_us * 1e-6:8.1f} s  alt {alt_m:6.1f} m"
    s = ap.status
    return (
        f"t {sim.time_us * 1e-6:8.1f} s  {s.mode_name:<8} {'ARMED   ' if s.armed else 'disarmed'}  "
        f"alt {alt_m:6.1f} m  "
        f"battery {t.battery_voltage_v:5.2f} V {t.battery_current_a:6.2f} A {s.battery_remaining_pct:5.1f} %"
    )


class StatusLine:
    """The live one-line status of every vehicle on stderr (``prefix`` says where to connect)."""

    def __init__(self, vehicles: Sequence[Vehicle], prefix: str = "") -> None:
        self.vehicles = list(vehicles)
        self.prefix = prefix
        self._shown = False

    def __call__(self, _time_us: int) -> None:
        line = " | ".join(status_line(v) for v in self.vehicles)
        sys.stderr.write("\r" + self.prefix + line + " ")
        sys.stderr.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


class _FlightsOver:
    """``stop_when="flight"``: every vehicle the autopilot flies has flown and disarmed. Quiet
    (``sitl.scheduler``) while it is not: only their flight monitors' firings change it."""

    def __init__(self, flown: Sequence[Vehicle]) -> None:
        self.flown = list(flown)

    def __call__(self) -> bool:
        return all(v.flight_over() for v in self.flown)

    def quiet(self) -> tuple | None:
        return None if self() else ()


def run_vehicles(
    vehicles: Sequence[Vehicle],
    end_us: int,
    speed: float | None = None,
    pacer_rate_hz: int = PACER_RATE_HZ,
    display: str | None = "progress",
    status_prefix: str = "",
    stop_when: str | Callable[[], bool] | None = None,
    stop_event: threading.Event | None = None,
    on_started: Callable[[], None] | None = None,
    pacer: Pacer | None = None,
) -> tuple[bool, float, dict[str, float]]:
    """Run ``vehicles`` to ``end_us`` [µs] of sim time; returns (interrupted, wall [s], lateness [ms]).

    ``speed``: sim seconds per wall second (None: as fast as possible). ``display``: "progress"
    (bar once a run takes 2 s), "status" (the live status line) or None. ``stop_when``: "flight"
    (every vehicle the autopilot flies has flown and disarmed), a callable, or None (the duration);
    ``stop_event`` ends the run from another thread. ``on_started`` runs once every vehicle has
    started (its links are open); ``pacer``: the Pacer to use (its lateness read by the caller).
    Ctrl-C ends the run with ``interrupted``; every vehicle is
    stopped and its log and taps closed in the ``finally``.
    """
    lead = vehicles[0]
    for v in vehicles:
        v.compose()
    pacer = pacer if pacer is not None else Pacer(speed)
    if pacer.speed is not None:
        lead.sched.every(pacer_rate_hz, pacer.wait, "pacer")
    shown: Any = None
    if display == "progress":
        shown = Progress(end_us)
    elif display == "status":
        shown = StatusLine(vehicles, status_prefix)
    if shown is not None:
        lead.sched.every(PROGRESS_RATE_HZ if display == "progress" else STATUS_RATE_HZ, shown, display)
    conditions: list[Callable[[], bool]] = []
    if stop_when == "flight":
        flown = [v for v in vehicles if v.monitor is not None]
        if flown:
            conditions.append(_FlightsOver(flown))
    elif callable(stop_when):
        conditions.append(stop_when)
    if stop_event is not None:
        conditions.append(stop_event.is_set)
    should_stop = None  # asked after every firing: the one condition itself when there is one
    if len(conditions) == 1:
        should_stop = conditions[0]
    elif conditions:
        should_stop = lambda: any(c() for c in conditions)  # noqa: E731
    interrupted = False
    t0 = time.perf_counter()
    try:
        for v in vehicles:
            v.start()
        if on_started is not None:
            on_started()
        if len(vehicles) == 1:
            lead.sched.run_until(end_us, should_stop)
        else:
            t_us = min(v.sim.time_us for v in vehicles)
            while t_us < end_us and not (should_stop is not None and should_stop()):
                t_us = min(end_us, t_us + MULTI_VEHICLE_SLICE_US)
                for v in vehicles:
                    v.sched.run_until(t_us)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        if shown is not None:
            shown.close()
        for v in vehicles:
            v.stop()
    return interrupted, wall, pacer.lateness_percentiles_ms()


class ServedVehicle:
    """A simulated vehicle served over MAVLink from a background thread (tests, examples, notebooks).

    ``with ServedVehicle(["udpin://127.0.0.1:24560"], speedup=5) as v: ...`` starts the simulation
    paced at ``speedup`` x real time; ``v.endpoint`` is its MAVLink endpoint, ``v.sim`` the physics,
    ``v.autopilot`` the embedded autopilot. The same composition as ``sitl run`` (:class:`Vehicle`).
    """

    def __init__(
        self,
        urls: Sequence[str],
        speedup: float | None = 5.0,
        sysid: int = 1,
        scenario: Any = None,
        mission: MissionPlan | None = None,
        auto_start: bool = False,
    ) -> None:
        from bridges.mavlink.endpoint import MavlinkEndpoint
        from sitl.embedded import scale_link_timeouts

        self.scenario = scenario if scenario is not None else ground_scenario()
        # no script: a test or notebook flies it (as before: the scenario's [autopilot] table is not run)
        self.vehicle = Vehicle(self.scenario, flyer="embedded", script={},
                               mission=mission, auto_start=auto_start)  # fmt: skip
        self.sim = self.vehicle.sim
        self.backend = self.vehicle.embedded
        self.autopilot = self.vehicle.autopilot
        self.endpoint = MavlinkEndpoint(self.autopilot, urls=urls, sysid=sysid)
        self.vehicle.attach_endpoint(self.endpoint)
        self.speedup = speedup
        self.pacer = Pacer(speedup)  # its lateness: bench/flood.py
        scale_link_timeouts(self.autopilot, speedup)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._started = threading.Event()
        self.error: BaseException | None = None

    def __enter__(self) -> ServedVehicle:
        # compile before the first heartbeat: the vehicle answers as soon as it speaks
        warm_up([vehicle_estimator(self.vehicle)])

        def run() -> None:
            try:
                run_vehicles([self.vehicle], self.scenario.duration_us, speed=self.speedup,
                             pacer_rate_hz=SERVED_PACER_RATE_HZ, display=None, stop_event=self._stop,
                             on_started=self._started.set, pacer=self.pacer)  # fmt: skip
            except BaseException as exc:  # noqa: BLE001  (reported by the owner of the thread)
                self.error = exc
            finally:
                self._started.set()

        self._thread = threading.Thread(target=run, name="sitl-vehicle", daemon=True)
        self._thread.start()
        self._started.wait(timeout=30.0)  # the links are open when the caller goes on
        if self.error is not None:
            raise self.error
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)


def ground_scenario(
    name: str = "hover", duration_s: float = SERVE_DURATION_S, overrides: dict[str, Any] | None = None
) -> Scenario:
    """A bundled scenario with the vehicle on the ground at home (for the embedded autopilot to fly)."""
    from sitl.scenario import load_scenario

    o: dict[str, Any] = {
        "initial.position_ned_m": [0.0, 0.0, 0.0],
        "initial.on_ground": True,
        "scenario.duration_s": duration_s,
    }
    o.update(overrides or {})
    return load_scenario(name, o)


VEHICLE_SPACING_M = 5.0  # [m] east between the vehicles of --vehicles N (vehicle 1 at home)


def vehicle_scenario(scenario: Scenario, index: int) -> Scenario:
    """Vehicle ``index`` (0-based) of ``--vehicles``: the scenario, ``index`` x 5 m east, seed + index."""
    if index == 0:
        return scenario
    from sitl.scenario import scenario_from_dict

    doc = scenario.to_dict()
    pos = list(doc["initial"].get("position_ned_m", [0.0, 0.0, 0.0]))
    doc["initial"]["position_ned_m"] = [pos[0], pos[1] + VEHICLE_SPACING_M * index, pos[2]]
    doc["scenario"]["seed"] = int(doc["scenario"].get("seed", 0)) + index
    doc["scenario"]["airframe"] = str(scenario.airframe_path)
    return scenario_from_dict(doc, source_path=getattr(scenario, "source_path", None))


def _fly_scratch(estimator: str, compiled_ticks: bool) -> None:
    """A scratch vehicle on the ground at home takes off and flies 0.2 s (:mod:`sitl.warm_up`); on the
    plain ticks, or (``compiled_ticks``) on ``control_ticks`` whatever the gate says."""
    from bridges.mavlink.endpoint import MavlinkEndpoint
    from sitl.warm_up import WARM_SIM_US

    scratch = Vehicle(ground_scenario("hover", 1.0), flyer="embedded",
                      script={"takeoff_s": 0.0, "estimator": estimator})  # fmt: skip
    assert scratch.embedded is not None
    scratch.embedded.compiled_ticks_exempt = compiled_ticks
    # a link-less endpoint: what a served vehicle's endpoint calls is loaded here too, not on its first
    # service tick, where it would wait for numba's compiler lock behind the background compile
    scratch.attach_endpoint(MavlinkEndpoint(scratch.autopilot, urls=[], sysid=1), serve=False)
    run_vehicles([scratch], WARM_SIM_US, display=None)


def vehicle_estimator(vehicle: Vehicle) -> str:
    """The estimator the embedded autopilot of ``vehicle`` flies on ("truth" or "ekf")."""
    from sitl.autopilot.estimator import DEFAULT_ESTIMATOR

    table = vehicle.embedded.table if vehicle.embedded is not None else {}
    return str(table.get("estimator", DEFAULT_ESTIMATOR))


def warm_up(estimators: Sequence[str] | None = None, background: bool = True) -> None:
    """Compile (or load from the cache) the kernels a served vehicle runs before it speaks, once per
    process (:mod:`sitl.warm_up`): the plain ticks of ``estimators`` (default: the default estimator)
    now, ``control_ticks`` on a background thread (``background`` False: now too). The first tick of
    a served run then takes microseconds, not seconds."""
    from sitl.autopilot.estimator import DEFAULT_ESTIMATOR
    from sitl.warm_up import warm_up_with

    warm_up_with(_fly_scratch, estimators or (DEFAULT_ESTIMATOR,), background)
