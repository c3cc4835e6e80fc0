"""Commander: arming (pre-arm checks, auto-disarm after landing) and which mode may be entered.

The commander decides; the navigator (``navigator.py``) flies the mode once entered. Mode switches
go through the ``enter_mode`` callable the facade gives it (``Autopilot._enter_mode``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from sitl.autopilot.battery import BatteryMonitor
from sitl.autopilot.failsafe import Failsafe
from sitl.autopilot.land_detector import LandDetector
from sitl.autopilot.modes import HOLD, LAND, MISSION, OFFBOARD, READY, RTL, TAKEOFF, Mode
from sitl.autopilot.navigator import Navigator
from sitl.autopilot.offboard import Offboard
from sitl.autopilot.state import FlightState
from sitl.autopilot.types import (
    ACCEPTED,
    MAIN_AUTO,
    MAV_RESULT_DENIED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    MODE_NAMES,
    CommandResult,
)


class Commander:
    """Arming state machine and the mode-switch rules (failsafes, preconditions of each mode)."""

    def __init__(
        self,
        state: FlightState,
        failsafe: Failsafe,
        battery: BatteryMonitor,
        land_detector: LandDetector,
        navigator: Navigator,
        offboard: Offboard,
        enter_mode: Callable[[Mode], None],
    ) -> None:
        self.state = state
        self.failsafe = failsafe
        self.battery = battery
        self.land_detector = land_detector
        self.navigator = navigator
        self.offboard = offboard
        self.enter_mode = enter_mode
        self.has_flown = False  # since arming: auto-disarm after landing (COM_DISARM_LAND)

    # ------------------------------------------------------------------ arming
    def prearm_failure(self) -> str:
        """Why arming is refused ("" = ready): estimate, GPS fix, landed, battery."""
        s = self.state
        p, est = s.params, s.estimator
        if not est.valid:
            return "no state estimate"
        if not p["COM_ARM_WO_GPS"] and est.gps_fix_type < 3:
            return f"no 3D GPS fix (fix type {est.gps_fix_type})"
        health = getattr(est, "prearm_failure", None)  # the EKF's checks (sitl/autopilot/estimator.py)
        reason = health() if health is not None else ""
        if reason:
            return reason
        if not s.landed:
            return "vehicle not landed"
        rem = self.battery.remaining
        if not math.isfinite(rem):
            return "no battery status"
        if rem < p["BAT_CRIT_THR"]:
            return f"battery {100 * rem:.0f} % below critical threshold {100 * p['BAT_CRIT_THR']:.0f} %"
        return ""

    def arm(self, force: bool) -> CommandResult:
        """Arm after the pre-arm checks (``force`` skips them); re-homes on the ground (PX4) unless
        home was set by command, then re-enters the current mode."""
        s = self.state
        if not force:
            reason = self.prearm_failure()
            if reason:
                s.event(MAV_SEVERITY_CRITICAL, f"Arming denied: {reason}")
                return CommandResult(MAV_RESULT_DENIED, f"Arming denied: {reason}")
        s.armed = True
        self.has_flown = False
        self.failsafe.rearm(self.battery.warning)
        if s.home.ned is None or (s.landed and not s.home.user):
            s.set_home_here(s.pos_vel()[0])
        s.event(MAV_SEVERITY_INFO, "Armed")
        self.enter_mode(s.mode)
        return ACCEPTED

    def disarm(self, text: str) -> None:
        """Disarm now, with the event ``text``."""
        self.state.armed = False
        self.state.event(MAV_SEVERITY_INFO, text)

    def auto_disarm(self) -> None:
        """Landed after flying: disarm once landed for COM_DISARM_LAND [s] (< 0 = never)."""
        delay = self.state.params["COM_DISARM_LAND"]
        since = self.land_detector.landed_since_us
        if delay < 0 or since is None:
            return
        if self.state.time_us - since >= delay * 1e6:
            self.disarm("Disarmed after landing")

    # ------------------------------------------------------------------ modes
    def set_mode(self, main_mode: int, sub_mode: int) -> CommandResult:
        """Switch to a PX4 (main, sub) mode if its preconditions hold."""
        s = self.state
        mode = (int(main_mode), int(sub_mode) if main_mode == MAIN_AUTO else 0)
        if mode not in MODE_NAMES:
            return CommandResult(MAV_RESULT_UNSUPPORTED, f"Mode {main_mode}/{sub_mode} not supported")
        name = MODE_NAMES[mode]
        refusal = self.failsafe.mode_refusal(mode)
        if refusal:
            return CommandResult(MAV_RESULT_DENIED, refusal)
        if mode == TAKEOFF and not s.armed:
            return CommandResult(MAV_RESULT_DENIED, "Takeoff denied: not armed")
        if mode == MISSION and not self.navigator.mission:
            return CommandResult(MAV_RESULT_DENIED, "Mission denied: no mission")
        if mode in (RTL, LAND) and (not s.armed or s.landed):
            return CommandResult(MAV_RESULT_DENIED, f"{name} denied: not flying")
        if mode == OFFBOARD and not self.offboard.alive(s.time_us, s.params["COM_OF_LOSS_T"]):
            return CommandResult(MAV_RESULT_DENIED, "Offboard denied: no setpoint stream")
        if mode == MISSION:
            self.navigator.rewind_if_complete()
        if mode == s.mode and mode in (HOLD, READY) and s.armed:
            return ACCEPTED
        self.enter_mode(mode)
        return ACCEPTED

    def flying_refusal(self, what: str) -> CommandResult | None:
        """Denial of a command that needs the vehicle in the air (None = flying)."""
        if not self.state.armed or self.state.landed:
            return CommandResult(MAV_RESULT_DENIED, f"{what} denied: not flying")
        return None
