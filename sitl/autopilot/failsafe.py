"""Failsafes: the battery levels (COM_LOW_BAT_ACT) and the loss of offboard set-points, and what a
failsafe forbids.

Battery (COM_LOW_BAT_ACT, default 1): low -> warning (+ RETURN with 1); critical -> LAND (1, 2) or
RETURN (3); emergency -> LAND now (any action but 0), after which only LAND is accepted in the air.
Each level acts once per arming. The flags are :attr:`Failsafe.flags` (``AutopilotStatus.failsafe``).
"""

from __future__ import annotations

from sitl.autopilot.battery import WARNING_CRITICAL, WARNING_EMERGENCY, WARNING_LOW, WARNING_NONE
from sitl.autopilot.modes import LAND, MISSION, OFFBOARD, RTL, TAKEOFF, Mode
from sitl.autopilot.state import FlightState
from sitl.autopilot.types import (
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_EMERGENCY,
    MAV_SEVERITY_WARNING,
    MODE_NAMES,
)


class Failsafe:
    """Failsafe flags and the battery reaction; modes are switched by the caller."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self.flags = {
            "battery_low": False,
            "battery_critical": False,
            "battery_emergency": False,
            "offboard_loss": False,
            "rc_loss": False,  # NAV_RCL_ACT taken (sitl/autopilot/manual.py)
            "datalink_loss": False,  # NAV_DLL_ACT taken
            "motor_failure": False,  # detected from the ESC currents (failure_detector.py)
            "geofence": False,  # GF_ACTION taken (geofence.py)
            "battery_over_temperature": False,  # BAT_T_WARN reached: derated
            "battery_critical_temperature": False,  # BAT_T_CRIT reached: landing
        }
        self._battery_level_acted = WARNING_NONE

    def rearm(self, battery_level: int) -> None:
        """At arming: the battery levels reached so far do not act again."""
        self._battery_level_acted = battery_level

    def on_battery_level(self, level: int, remaining_pct: float) -> Mode | None:
        """React to the battery warning ``level`` (sitl.autopilot.battery WARNING_*); returns the
        mode to switch to, or None."""
        if level <= self._battery_level_acted:
            return None
        self._battery_level_acted = level
        s, f = self.state, self.flags
        act = s.params["COM_LOW_BAT_ACT"]
        in_air = s.armed and not s.landed
        pct = remaining_pct
        if level == WARNING_LOW:
            f["battery_low"] = True
            s.event(MAV_SEVERITY_WARNING, f"Low battery level: {pct:.0f} % remaining")
            if act == 1 and in_air and s.mode not in (RTL, LAND):
                s.event(MAV_SEVERITY_WARNING, "Failsafe: low battery, returning")
                return RTL
        elif level == WARNING_CRITICAL:
            f["battery_low"] = f["battery_critical"] = True
            s.event(MAV_SEVERITY_CRITICAL, f"Critical battery level: {pct:.0f} % remaining")
            if in_air and act in (1, 2) and s.mode != LAND:
                s.event(MAV_SEVERITY_CRITICAL, "Failsafe: critical battery, landing")
                return LAND
            if in_air and act == 3 and s.mode not in (RTL, LAND):
                s.event(MAV_SEVERITY_CRITICAL, "Failsafe: critical battery, returning")
                return RTL
        elif level == WARNING_EMERGENCY:
            f["battery_low"] = f["battery_critical"] = f["battery_emergency"] = True
            s.event(MAV_SEVERITY_EMERGENCY, f"Emergency battery level: {pct:.0f} % remaining, land now")
            if in_air and act != 0 and s.mode != LAND:
                return LAND
        return None

    def on_battery_temperature(self, temperature_c: float) -> Mode | None:
        """React to the pack temperature [degC] of a BATTERY_STATUS (NaN: unknown, nothing done).

        At BAT_T_WARN: a warning and the derating flag (the caller limits the horizontal speed to
        BAT_T_DERATE of MPC_XY_VEL_MAX: less power than a full-speed leg); at BAT_T_CRIT: LAND in
        the air. Each acts once; the derating ends 5 K below BAT_T_WARN (hysteresis)."""
        if not temperature_c == temperature_c:
            return None
        s, f = self.state, self.flags
        warn, crit = s.params["BAT_T_WARN"], s.params["BAT_T_CRIT"]
        if f["battery_over_temperature"] and temperature_c < warn - 5.0:
            f["battery_over_temperature"] = False
            s.event(MAV_SEVERITY_WARNING, f"Battery temperature back to {temperature_c:.1f} degC")
            return None
        if temperature_c >= warn and not f["battery_over_temperature"]:
            f["battery_over_temperature"] = True
            s.event(MAV_SEVERITY_WARNING, f"Battery over temperature: {temperature_c:.1f} degC, derating")
        if temperature_c >= crit and not f["battery_critical_temperature"]:
            f["battery_critical_temperature"] = True
            s.event(MAV_SEVERITY_CRITICAL, f"Battery critical temperature: {temperature_c:.1f} degC")
            if s.armed and not s.landed and s.mode != LAND:
                s.event(MAV_SEVERITY_CRITICAL, "Failsafe: battery temperature, landing")
                return LAND
        return None

    def offboard_lost(self) -> None:
        """Offboard set-points stopped for COM_OF_LOSS_T (the caller holds)."""
        self.flags["offboard_loss"] = True
        self.state.event(MAV_SEVERITY_WARNING, "Failsafe: offboard setpoints lost, holding")

    def mode_refusal(self, mode: Mode) -> str:
        """Why an active failsafe forbids switching to ``mode`` ("" = allowed)."""
        s, f = self.state, self.flags
        name = MODE_NAMES[mode]
        if f["battery_emergency"] and mode != LAND and s.armed and not s.landed:
            return f"{name} denied: battery emergency, landing"
        if f["battery_critical"] and mode in (TAKEOFF, MISSION, OFFBOARD) and s.armed:
            return f"{name} denied: battery critical"
        return ""

    @property
    def battery_critical(self) -> bool:
        """Critical or emergency battery level reached."""
        return self.flags["battery_critical"] or self.flags["battery_emergency"]
