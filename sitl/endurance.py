"""``sitl endurance``: fly until the battery failsafe lands the vehicle or the pack cannot hold altitude.

The vehicle is flown by the embedded autopilot: the scenario's ``[autopilot]`` table if it has one
(a mission, say), otherwise take off at 1 s and hold 5 m above home. The run ends when the vehicle
is on the ground and disarmed after having flown, when the pack's protection cuts off, when the
altitude can no longer be held (more than ``ALT_LOST_M`` below the set-point for ``ALT_LOST_S``
while not landing), or at the scenario's duration (a cap).

The report (also ``--json``) is a pure function of the scenario and seed: no wall-clock figures in
it, so two runs with the same seed give identical JSON.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import bridges.fmi  # noqa: F401  (fills the core hooks for imported FMUs: battery, load checks)
from bridges.logs.columnar import AUTOPILOT_COLUMNS, ColumnarLog, FlightState
from sitl.autopilot.battery import WARNING_NAMES
from sitl.autopilot.types import MAIN_AUTO, MODE_NAMES, SUB_LAND, SUB_RTL
from sitl.embedded import EmbeddedAutopilotBackend
from sitl.requirements import (
    DEFAULT_MAX_IMPACT_M_S,
    Requirement,
    annotate_unmet,
    exit_code_and_line,
    standard_requirements,
)
from sitl.runner import backend_task
from sitl.scenario import Scenario
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation
from vehicle.layout import A_CUT, X_POS

DEFAULT_TABLE = {"takeoff_s": 1.0, "takeoff_alt_m": 5.0}
MONITOR_RATE_HZ = 50
ALT_LOST_M = 1.0  # [m] below the altitude set-point ...
ALT_LOST_S = 2.0  # [s] ... for this long: the pack can no longer hold altitude


@dataclass
class EnduranceResult:
    """Figures of one endurance flight (SI; times from the start of the simulation)."""

    scenario: str
    seed: int
    end_reason: str
    sim_time_s: float
    takeoff_time_s: float | None
    touchdown_time_s: float | None
    flight_time_s: float
    threshold_times_s: dict[str, float | None]
    altitude_lost_time_s: float | None
    min_voltage_v: float
    energy_battery_j: float
    energy_motors_j: float
    soc_at_touchdown: float | None
    final_soc: float
    remaining_at_touchdown_pct: float | None
    events: list[tuple[float, int, str]] = field(default_factory=list)
    impact_speed_m_s: float | None = None  # hardest touchdown [m/s]; None: never touched down
    battery_cut_off: bool = False  # the pack's protection cut the motors off
    max_battery_temperature_c: float | None = None  # [degC] hottest pack node of the flight
    max_motor_temperature_c: float | None = None  # [degC] hottest winding of the flight
    wall_s: float = 0.0  # not part of the JSON (not reproducible)

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k != "wall_s"}
        d["events"] = [list(e) for e in self.events]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


class _Monitor:
    def __init__(self, sim: Simulation, backend: EmbeddedAutopilotBackend) -> None:
        self.sim, self.backend = sim, backend
        self.ap = backend.autopilot
        self.takeoff_us: int | None = None
        self.touchdown_us: int | None = None
        self.soc_td: float | None = None
        self.rem_td: float | None = None
        self.thresholds: dict[str, float | None] = {WARNING_NAMES[k]: None for k in (1, 2, 3)}
        self.alt_low_since: int | None = None
        self.alt_lost_us: int | None = None
        self.reason = ""

    def __call__(self, time_us: int) -> None:
        ap, sim = self.ap, self.sim
        level = ap.battery.warning
        for k in range(1, level + 1):
            name = WARNING_NAMES[k]
            if self.thresholds[name] is None:
                self.thresholds[name] = time_us * 1e-6
        flying = ap.armed and not ap.landed
        if flying and self.takeoff_us is None:
            self.takeoff_us = time_us
        if self.takeoff_us is not None and self.touchdown_us is None and ap.landed:
            self.touchdown_us = time_us
            self.soc_td = sim.soc
            self.rem_td = ap.status.battery_remaining_pct
        # altitude hold: only while a position set-point is held (not landing, not taking off)
        sp_d = ap.setpoint.pos[2]
        landing = ap.mode in ((MAIN_AUTO, SUB_LAND), (MAIN_AUTO, SUB_RTL))
        if flying and not landing and math.isfinite(sp_d) and ap.mode[1] != 2:
            below = float(sim.x[X_POS + 2]) - sp_d  # NED down: positive = below the set-point
            if below > ALT_LOST_M:
                if self.alt_low_since is None:
                    self.alt_low_since = time_us
                elif time_us - self.alt_low_since >= ALT_LOST_S * 1e6 and self.alt_lost_us is None:
                    self.alt_lost_us = self.alt_low_since
            else:
                self.alt_low_since = None
        if self.touchdown_us is not None and not ap.armed:
            self.reason = "landed and disarmed"
        elif sim.aux[A_CUT] > 0.5:
            self.reason = "battery cut-off"
        elif self.alt_lost_us is not None:
            self.reason = "altitude could no longer be held"

    def stop(self) -> bool:
        return bool(self.reason)


def autopilot_flight_state(ap: Any) -> Callable[[], FlightState]:
    """What the embedded autopilot ``ap`` reports to a log: armed, mode name, position set-point."""

    def state() -> FlightState:
        sp = ap.setpoint.pos
        return FlightState(bool(ap.armed), MODE_NAMES.get(ap.mode, str(ap.mode)),
                           (float(sp[0]), float(sp[1]), float(sp[2])))  # fmt: skip

    return state


def run_endurance(scenario: Scenario, log_path: str | Path | None = None) -> EnduranceResult:
    """Fly the endurance flight of ``scenario`` (see the module docstring); ``log_path``: a
    columnar log of it, with the autopilot's mode and set-point columns (for ``--report``)."""
    sim = Simulation(scenario)
    table = scenario.autopilot if scenario.autopilot else DEFAULT_TABLE
    backend = EmbeddedAutopilotBackend(sim, table=table)
    sched = Scheduler(sim)
    pl = scenario.payload  # as the runner does: attached at attach_s (now, if 0), released at release_s
    if pl.mass_kg > 0.0:
        if pl.attach_s == 0.0:
            sim.set_payload(True)
        else:
            sched.at(round(pl.attach_s * 1e6), lambda _t: sim.set_payload(True), "payload attach")
        if pl.release_s is not None:
            sched.at(round(pl.release_s * 1e6), lambda _t: sim.set_payload(False), "payload release")
    sched.every(backend.rate_hz, backend_task(backend, sim), "autopilot")
    if scenario.wind.gust_std_m_s > 0.0:  # a steady wind is set once (Simulation), no task to redo it
        sched.every(50, lambda _t: sim.update_wind(1.0 / 50), "wind")
    mon = _Monitor(sim, backend)
    sched.every(MONITOR_RATE_HZ, mon, "endurance monitor")
    log = None
    if log_path is not None:
        log = ColumnarLog(log_path, extra_columns=AUTOPILOT_COLUMNS)
        sched.every(scenario.log.rate_hz, log.sampler(sim, autopilot_flight_state(backend.autopilot)), "log")
    backend.start()
    t0 = time.perf_counter()
    try:
        sched.run_until(scenario.duration_us, mon.stop)
    finally:
        backend.stop()
        if log is not None:
            log.close()
    wall = time.perf_counter() - t0
    s = sim.summary()
    end = mon.reason or "duration reached"
    t_end = sim.time_us
    takeoff = mon.takeoff_us * 1e-6 if mon.takeoff_us is not None else None
    touchdown = mon.touchdown_us * 1e-6 if mon.touchdown_us is not None else None
    flight = 0.0
    if takeoff is not None:
        flight = (touchdown if touchdown is not None else t_end * 1e-6) - takeoff

    def r(x: float | None, nd: int = 6) -> float | None:
        return None if x is None or not math.isfinite(x) else round(float(x), nd)

    return EnduranceResult(
        scenario=scenario.meta.name,
        seed=scenario.meta.seed,
        end_reason=end,
        sim_time_s=r(t_end * 1e-6),
        takeoff_time_s=r(takeoff),
        touchdown_time_s=r(touchdown),
        flight_time_s=r(flight),
        threshold_times_s={k: r(v) for k, v in mon.thresholds.items()},
        altitude_lost_time_s=r(mon.alt_lost_us * 1e-6) if mon.alt_lost_us is not None else None,
        min_voltage_v=r(s["min_bus_voltage_v"]),
        energy_battery_j=r(s["energy_battery_j"], 3),
        energy_motors_j=r(s["energy_motors_j"], 3),
        soc_at_touchdown=r(mon.soc_td),
        final_soc=r(s["final_soc"]),
        remaining_at_touchdown_pct=r(mon.rem_td, 3),
        events=[(round(t * 1e-6, 6), sev, text) for t, sev, text in backend.events],
        impact_speed_m_s=r(s["impact_speed_m_s"]),
        battery_cut_off=bool(s["battery_cut_off"]),
        max_battery_temperature_c=r(s["max_battery_temperature_c"], 3),
        max_motor_temperature_c=r(s["max_motor_temperature_c"], 3),
        wall_s=wall,
    )


def format_report(res: EnduranceResult) -> str:
    def t(x: float | None) -> str:
        return "never" if x is None else f"{x:8.1f} s"

    lines = [
        f"endurance     {res.scenario} (seed {res.seed}): {res.end_reason}",
        f"flight time   {res.flight_time_s:.1f} s ({res.flight_time_s / 60:.2f} min)   "
        f"takeoff {t(res.takeoff_time_s)}"
        f"   touchdown {t(res.touchdown_time_s)}",
        "thresholds    " + "   ".join(f"{k} {t(v)}" for k, v in res.threshold_times_s.items()),
        f"altitude      could no longer be held: {t(res.altitude_lost_time_s)}",
        f"battery       min voltage {res.min_voltage_v:.3f} V   energy {res.energy_battery_j / 1000:.1f} kJ "
        f"(motors {res.energy_motors_j / 1000:.1f} kJ)   SoC at touchdown "
        + ("n/a" if res.soc_at_touchdown is None else f"{100 * res.soc_at_touchdown:.2f} %")
        + (
            ""
            if res.remaining_at_touchdown_pct is None
            else f" (autopilot estimate {res.remaining_at_touchdown_pct:.1f} %)"
        ),
        f"temperatures  battery max {res.max_battery_temperature_c} degC   motor winding max "
        f"{res.max_motor_temperature_c} degC",
        f"sim time      {res.sim_time_s:.1f} s   wall {res.wall_s:.2f} s   real-time factor "
        f"{res.sim_time_s / res.wall_s if res.wall_s > 0 else float('inf'):.0f}x",
    ]
    return "\n".join(lines)


def requirements(
    res: EnduranceResult,
    flight_time_min: float | None = None,
    landing_soc_pct: float | None = None,
    min_voltage_v: float | None = None,
    max_impact_m_s: float | None = DEFAULT_MAX_IMPACT_M_S,
) -> list[Requirement]:
    """The standard requirements (:mod:`sitl.requirements`) of an endurance flight.

    An unmet requirement's reason also names how the flight ended ("no touchdown: duration
    reached"), so that the one line of ``exit_code_and_line`` says why.
    """
    reqs = standard_requirements(
        res.to_dict(),
        flight_time_min=flight_time_min,
        landing_soc_pct=landing_soc_pct,
        min_voltage_v=min_voltage_v,
        max_impact_m_s=max_impact_m_s,
    )
    ended = res.end_reason if res.touchdown_time_s is not None else f"no touchdown: {res.end_reason}"
    return annotate_unmet(reqs, ended)


def check_requirements(
    res: EnduranceResult, flight_time_min: float | None, landing_soc_pct: float | None
) -> str:
    """The unmet requirements as one line ("" when all are met): :func:`requirements` through
    :func:`sitl.requirements.exit_code_and_line` (kept for callers of the first version)."""
    code, line = exit_code_and_line(requirements(res, flight_time_min, landing_soc_pct, max_impact_m_s=None))
    return line.removeprefix("requirement not met: ") if code else ""


def write_json(res: EnduranceResult, path: str | Path) -> None:
    Path(path).write_text(res.to_json() + "\n", encoding="utf-8")
