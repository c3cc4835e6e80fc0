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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sitl.autopilot.battery import WARNING_NAMES
from sitl.autopilot.types import MAIN_AUTO, SUB_LAND, SUB_RTL
from sitl.requirements import (
    DEFAULT_MAX_IMPACT_M_S,
    Requirement,
    annotate_unmet,
    exit_code_and_line,
    standard_requirements,
)
from sitl.run_loop import Vehicle, run_vehicles
from sitl.scenario import Scenario
from vehicle.layout import A_CUT, X_POS

DEFAULT_TABLE = {"takeoff_s": 1.0, "takeoff_alt_m": 5.0}
MONITOR_RATE_HZ = 50
ALT_LOST_M = 1.0  # [m] below the altitude set-point ...
ALT_LOST_S = 2.0  # [s] ... for this long: the pack can no longer hold altitude
_LANDING_MODES = ((MAIN_AUTO, SUB_LAND), (MAIN_AUTO, SUB_RTL))  # no altitude set-point held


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
    """The endurance figures beyond the flight monitor's: battery thresholds, altitude lost, why it ended."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.sim = vehicle.sim
        self.ap = vehicle.autopilot
        self.flight = vehicle.monitor  # takeoff, touchdown, state of charge at touchdown
        self.thresholds: dict[str, float | None] = {WARNING_NAMES[k]: None for k in (1, 2, 3)}
        self.alt_low_since: int | None = None
        self.alt_lost_us: int | None = None
        self.reason = ""
        self._level_seen = 0  # the highest battery warning level whose thresholds are recorded

    def __call__(self, time_us: int) -> None:
        st = self.ap.state  # the autopilot's flight state (armed, landed, mode, set-point)
        level = self.ap.battery.warning
        if level > self._level_seen:
            for k in range(1, level + 1):
                name = WARNING_NAMES[k]
                if self.thresholds[name] is None:
                    self.thresholds[name] = time_us * 1e-6
            self._level_seen = level
        # altitude hold: only while a position set-point is held (not landing, not taking off)
        mode = st.mode
        if not st.armed or st.landed or mode in _LANDING_MODES or mode[1] == 2:
            return
        sp_d = st.sp.pos[2]
        if math.isfinite(sp_d):
            below = float(self.sim.x[X_POS + 2]) - sp_d  # NED down: positive = below the set-point
            if below > ALT_LOST_M:
                if self.alt_low_since is None:
                    self.alt_low_since = time_us
                elif time_us - self.alt_low_since >= ALT_LOST_S * 1e6 and self.alt_lost_us is None:
                    self.alt_lost_us = self.alt_low_since
            else:
                self.alt_low_since = None

    def quiet(self) -> tuple | None:
        """``sitl.scheduler`` quiet task: the rows under which the next firing changes nothing (no new
        battery warning; holding altitude: the vehicle not more than ``ALT_LOST_M`` below the
        set-point), or None."""
        ap = self.ap
        if ap.battery.warning > self._level_seen:
            return None
        st = ap.state
        mode = st.mode
        if not st.armed or st.landed or mode in _LANDING_MODES or mode[1] == 2:
            return ()
        sp_d = st.sp.pos[2]
        if not math.isfinite(sp_d):
            return ()
        if self.alt_low_since is not None:
            return None
        return (("x", X_POS + 2, float(sp_d), ALT_LOST_M),)

    def stop_quiet(self) -> tuple | None:
        """The rows under which :meth:`stop` stays False (the pack's cut-off not set), or None."""
        if (self.flight.touchdown_us is not None and not self.ap.armed) or self.alt_lost_us is not None:
            return None
        return (("aux", A_CUT, 0.0, 0.5),)

    def stop(self) -> bool:
        """Why the flight is over ("" while it is not), after every task of the tick has run."""
        if self.flight.touchdown_us is not None and not self.ap.armed:
            self.reason = "landed and disarmed"
        elif self.sim.aux[A_CUT] > 0.5:
            self.reason = "battery cut-off"
        elif self.alt_lost_us is not None:
            self.reason = "altitude could no longer be held"
        return bool(self.reason)


class _StopRule:
    """``_Monitor.stop`` as the run's stop condition, with its ``quiet`` rows (``sitl.scheduler``)."""

    def __init__(self, mon: _Monitor) -> None:
        self.mon = mon
        self.quiet = mon.stop_quiet

    def __call__(self) -> bool:
        return self.mon.stop()


def run_endurance(
    scenario: Scenario, log_path: str | None = None, taps: Sequence[Any] = (), tlog: Any = None
) -> EnduranceResult:
    """Fly the endurance flight of ``scenario`` (see the module docstring); ``log_path``, ``taps``
    and ``tlog`` (a TlogWriter: the telemetry a ground station would have received) as ``sitl run``."""
    table = scenario.autopilot if scenario.autopilot else DEFAULT_TABLE
    vehicle = Vehicle(scenario, flyer="embedded", script=table, log_path=log_path, taps=taps)
    if tlog is not None:
        from sitl.cli.taps import attach_mavlink

        attach_mavlink(vehicle, [], 1, tlog, served=False)
    mon = _Monitor(vehicle)
    vehicle.extra_tasks.append((MONITOR_RATE_HZ, mon))
    interrupted, wall, _ = run_vehicles([vehicle], scenario.duration_us, display=None,
                                        stop_when=_StopRule(mon))  # fmt: skip
    if interrupted:
        raise KeyboardInterrupt
    sim, backend, flight = vehicle.sim, vehicle.embedded, vehicle.monitor
    s = sim.summary()
    end = mon.reason or "duration reached"
    t_end = sim.time_us
    takeoff = flight.takeoff_us * 1e-6 if flight.takeoff_us is not None else None
    touchdown = flight.touchdown_us * 1e-6 if flight.touchdown_us is not None else None
    flight_s = 0.0
    if takeoff is not None:
        flight_s = (touchdown if touchdown is not None else t_end * 1e-6) - takeoff

    def r(x: float | None, nd: int = 6) -> float | None:
        return None if x is None or not math.isfinite(x) else round(float(x), nd)

    return EnduranceResult(
        scenario=scenario.meta.name,
        seed=scenario.meta.seed,
        end_reason=end,
        sim_time_s=r(t_end * 1e-6),
        takeoff_time_s=r(takeoff),
        touchdown_time_s=r(touchdown),
        flight_time_s=r(flight_s),
        threshold_times_s={k: r(v) for k, v in mon.thresholds.items()},
        altitude_lost_time_s=r(mon.alt_lost_us * 1e-6) if mon.alt_lost_us is not None else None,
        min_voltage_v=r(s["min_bus_voltage_v"]),
        energy_battery_j=r(s["energy_battery_j"], 3),
        energy_motors_j=r(s["energy_motors_j"], 3),
        soc_at_touchdown=r(flight.landing_soc),
        final_soc=r(s["final_soc"]),
        remaining_at_touchdown_pct=r(flight.landing_remaining_pct, 3),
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
