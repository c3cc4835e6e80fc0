"""Served vehicles: the embedded autopilot flying one or more simulations behind MAVLink endpoints.

The run loop of ``sitl run`` (served) and ``sitl fly``: one simulation and scheduler per vehicle,
stepped in turn, paced, with a live status line, a flight monitor and the columnar log.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import bridges.fmi  # noqa: F401  (fills the core hooks for imported FMUs: battery, load checks)

SERVE_DURATION_S = 3600.0
STATUS_RATE_HZ = 2


def status_line(ap: Any, sim: Any) -> str:
    s = ap.status
    t = sim.truth()
    rem = s.battery_remaining_pct
    return (
        f"t {sim.time_us * 1e-6:8.1f} s  {s.mode_name:<8} {'ARMED   ' if s.armed else 'disarmed'}  "
        f"alt {-t.position_ned_m[2]:6.1f} m  "
        f"battery {t.battery_voltage_v:5.2f} V {t.battery_current_a:6.2f} A {rem:5.1f} %"
    )


VEHICLE_SPACING_M = 5.0  # [m] east between the vehicles of --vehicles N (vehicle 1 at home)


FLIGHT_MONITOR_HZ = 50


def vehicle_scenario(scenario: Any, index: int) -> Any:
    """Vehicle ``index`` (0-based) of ``--vehicles``: the scenario, ``index`` x 5 m east, seed + index."""
    if index == 0:
        return scenario
    from sitl.scenario import scenario_from_dict

    doc = scenario.to_dict()
    doc["initial"]["position_ned_m"] = [0.0, VEHICLE_SPACING_M * index, 0.0]
    doc["scenario"]["seed"] = int(doc["scenario"].get("seed", 0)) + index
    doc["scenario"]["airframe"] = str(scenario.airframe_path)
    return scenario_from_dict(doc, source_path=getattr(scenario, "source_path", None))


def vehicle_log_path(log_path: str | None, sysid: int, vehicles: int) -> str | None:
    """``--log PATH``: PATH for one vehicle; ``<stem>.vehicle<sysid><suffix>`` for each of several."""
    if not log_path or vehicles <= 1:
        return log_path
    from pathlib import Path

    p = Path(log_path)
    return str(p.with_name(f"{p.stem}.vehicle{sysid}{p.suffix}"))


class FlightMonitor:
    """Takeoff, touchdown and the state of charge at touchdown of one vehicle (for the summary)."""

    def __init__(self, backend: Any) -> None:
        self.backend = backend
        self.takeoff_us: int | None = None
        self.touchdown_us: int | None = None
        self.landing_soc: float | None = None

    def __call__(self, time_us: int) -> None:
        ap = self.backend.ap
        if self.takeoff_us is None:
            if ap.armed and not ap.landed:
                self.takeoff_us = time_us
        elif ap.landed and self.touchdown_us is None:
            self.touchdown_us = time_us
            self.landing_soc = float(self.backend.sim.soc)
        elif not ap.landed and self.touchdown_us is not None:  # took off again: the last landing counts
            self.touchdown_us = None
            self.landing_soc = None

    def figures(self, end_us: int) -> dict[str, Any]:
        """``flight_time_s`` (takeoff to touchdown, or to the end) and ``landing_soc`` when it landed."""
        if self.takeoff_us is None:  # landing_soc None: "not measured" (never final_soc, on the ground)
            return {"flight_time_s": 0.0, "landing_soc": None, "flight_end": "never took off"}
        end = self.touchdown_us if self.touchdown_us is not None else end_us
        out: dict[str, Any] = {"flight_time_s": (end - self.takeoff_us) * 1e-6,
                               "takeoff_time_s": self.takeoff_us * 1e-6}  # fmt: skip
        if self.touchdown_us is not None:
            out["touchdown_time_s"] = self.touchdown_us * 1e-6
            out["landing_soc"] = self.landing_soc
            out["flight_end"] = "landed"
        else:
            out["landing_soc"] = None
            out["flight_end"] = f"still flying at t = {end_us * 1e-6:.1f} s"
        return out


def _vehicle_tasks(sched: Any, scenario: Any, backend: Any, log_path: str | None) -> Any:
    """The runner's payload events and columnar log (with the autopilot columns) for a served vehicle."""
    sim = backend.sim
    pl = scenario.payload
    if pl.mass_kg > 0.0:
        if pl.attach_s == 0.0:
            sim.set_payload(True)
        else:
            sched.at(round(pl.attach_s * 1e6), lambda _t: sim.set_payload(True), "payload attach")
        if pl.release_s is not None:
            sched.at(round(pl.release_s * 1e6), lambda _t: sim.set_payload(False), "payload release")
    if not log_path:
        return None
    from bridges.logs import columnar as col

    log = col.ColumnarLog(log_path, extra_columns=col.AUTOPILOT_COLUMNS)

    def write_row(_t: int) -> None:
        e = sim.energies()
        row = col.row_from_truth(sim.truth(), sim.aux_throttle(), e["motor_input_j"], e["loads_j"])
        st = backend.ap.status
        row.extend(col.flight_values(col.FlightState(bool(st.armed), str(st.mode_name))))
        log.write(row)

    sched.every(scenario.log.rate_hz, write_row, "log")
    return log


def _flight_state(backend: Any) -> Any:
    """The taps' view of a served vehicle: armed and flight mode (``FlightState``)."""
    from bridges.logs.columnar import FlightState

    def state() -> FlightState:
        st = backend.ap.status
        return FlightState(bool(st.armed), str(st.mode_name))

    return state


def fly(
    scenario: Any,
    backend: Any,
    speed: float | None,
    quiet: bool,
    stop_when_done: bool,
    log_path: str | None = None,
) -> Any:
    """One served vehicle; see :func:`fly_vehicles`."""
    return fly_vehicles([scenario], [backend], speed, quiet, stop_when_done, [log_path])[0]


def fly_vehicles(
    scenarios: list[Any],
    backends: list[Any],
    speed: float | None,
    quiet: bool,
    stop_when_done: bool,
    log_paths: list[str | None] | None = None,
    taps: list[Any] | None = None,
) -> list[Any]:
    """Fly the vehicles (one simulation and scheduler each, stepped in turn 20 ms at a time when there
    are several) until the duration, Ctrl-C, or (``stop_when_done``) every vehicle flew and disarmed.

    ``taps`` (:class:`sitl.runner.Tap`, e.g. the ``--web`` rerun recorder) fly with the first
    vehicle, told its armed state and flight mode, and are closed in the ``finally``.

    The links open inside the ``try``: a Ctrl-C at any moment after the simulations exist ends the
    run with its summaries, logs closed. One RunResult per vehicle, its summary with
    ``flight_time_s`` (and ``landing_soc`` when it landed).
    """
    from sitl.clock import Pacer
    from sitl.runner import RunResult, backend_task
    from sitl.scheduler import Scheduler

    log_paths = list(log_paths or [None] * len(backends))
    scheds, logs, monitors = [], [], []
    pacer = Pacer(speed)
    for i, backend in enumerate(backends):
        sim = backend.sim
        sched = Scheduler(sim)
        sched.every(backend.rate_hz, backend_task(backend, sim), "mavlink autopilot")
        sched.every(50, lambda _t, sim=sim: sim.update_wind(1.0 / 50), "wind")
        monitor = FlightMonitor(backend)
        sched.every(FLIGHT_MONITOR_HZ, monitor, "flight monitor")
        if i == 0 and speed is not None:
            sched.every(250, pacer.wait, "pacer")
        if i == 0 and not quiet:

            def show(_t: int) -> None:
                line = " | ".join(status_line(b.ap, b.sim) for b in backends)
                sys.stderr.write("\r" + line + " ")
                sys.stderr.flush()

            sched.every(STATUS_RATE_HZ, show, "status")
        scheds.append(sched)
        monitors.append(monitor)
    flown = [False] * len(backends)

    def done() -> bool:
        if not stop_when_done:
            return False
        for i, b in enumerate(backends):
            flown[i] = flown[i] or b.ap.armed
        return all(f and not b.ap.armed for f, b in zip(flown, backends, strict=True))

    end_us = min(sc.duration_us for sc in scenarios)
    interrupted = False
    t0 = time.perf_counter()
    try:
        for sched, scenario, backend, path in zip(scheds, scenarios, backends, log_paths, strict=True):
            logs.append(_vehicle_tasks(sched, scenario, backend, path))
        for tap in taps or []:
            tap.start(backends[0].sim, _flight_state(backends[0]))
            scheds[0].every(tap.rate_hz, tap, tap.name)
        for backend in backends:
            backend.start()
        if len(scheds) == 1:
            scheds[0].run_until(end_us, should_stop=done)
        else:
            t_us = 0
            while t_us < end_us and not done():
                t_us = min(end_us, t_us + 20_000)
                for sched in scheds:
                    sched.run_until(t_us)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        for backend in backends:
            backend.stop()
        for log in logs:
            if log is not None:
                log.close()
        for tap in taps or []:
            try:
                tap.close()
            except Exception as exc:  # one broken sink must not hide the others or the summary
                print(f"sitl: closing {tap.name}: {exc}", file=sys.stderr)
        if not quiet:
            sys.stderr.write("\n")
    results = []
    logs += [None] * (len(backends) - len(logs))  # a Ctrl-C while they were being opened
    for backend, monitor, log, path in zip(backends, monitors, logs, log_paths, strict=True):
        summary = {**backend.sim.summary(), **monitor.figures(backend.sim.time_us)}
        results.append(RunResult(summary=summary, wall_s=wall, interrupted=interrupted,
                                 lateness_ms=pacer.lateness_percentiles_ms(),
                                 log_path=None if log is None else Path(path),
                                 log_rows=0 if log is None else log.rows_written))  # fmt: skip
    return results
