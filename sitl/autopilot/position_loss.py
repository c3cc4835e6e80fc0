"""Failsafe on the loss of the horizontal position estimate (the EKF no longer fuses GPS).

As PX4's commander does (COM_POS_FS_DELAY, then the "no global position" failsafe): in a mode that
needs the position (HOLD, MISSION, RETURN, TAKEOFF, ORBIT, OFFBOARD, POSCTL) the vehicle flies on
altitude only -- level, zero horizontal velocity on the estimate's (dead-reckoned) velocity,
altitude held -- and after :data:`ALT_HOLD_S` lands without horizontal position control (PX4's
Descend). With live stick input it switches to ALTCTL instead (the pilot flies). When the position
comes back during the altitude-only hold, the vehicle holds where it is. The estimator says whether
its position is valid (``position_valid``); the truth estimator has no such attribute and never
triggers this.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.manual import ALTCTL, MANUAL_MODES, POSCTL
from sitl.autopilot.modes import HOLD, LAND, Mode
from sitl.autopilot.state import FlightState
from sitl.autopilot.types import MAV_SEVERITY_CRITICAL, MAV_SEVERITY_INFO

ALT_HOLD_S = 3.0  # [s] altitude-only before landing (time for a GPS dropout to recover)


class PositionLossFailsafe:
    """Watches the estimator's ``position_valid``; returns the mode to enter."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self.active = False  # AutopilotStatus.failsafe["position_loss"]
        self.landing = False  # in the descend phase: no horizontal position control
        self._since_us = 0

    def step(self, time_us: int, manual_alive: bool) -> Mode | None:
        """At the 50 Hz step while armed; may set the altitude-only set-point."""
        s = self.state
        valid = getattr(s.estimator, "position_valid", True)
        if valid:
            if self.active and not self.landing:
                self.active = False
                s.event(MAV_SEVERITY_INFO, "Position estimate regained, holding")
                return HOLD
            return None
        if not self.active:
            if s.landed or (s.mode in MANUAL_MODES and s.mode != POSCTL) or s.mode == LAND:
                return None
            self.active = True
            self._since_us = time_us
            if manual_alive:
                s.event(MAV_SEVERITY_CRITICAL, "Failsafe: position lost, altitude control")
                return ALTCTL
            s.event(MAV_SEVERITY_CRITICAL, "Failsafe: position lost, holding altitude then landing")
            mode = HOLD if s.mode != HOLD else None
            self._altitude_only()
            return mode
        if self.landing or s.mode in MANUAL_MODES:
            if s.mode == LAND:
                self._no_horizontal()
            return None
        self._altitude_only()
        if time_us - self._since_us >= ALT_HOLD_S * 1e6:
            self.landing = True
            s.event(MAV_SEVERITY_CRITICAL, "Failsafe: position lost, landing")
            return LAND
        return None

    def after_enter(self) -> None:
        """After the caller entered the returned mode: drop the horizontal position set-point."""
        if self.active and self.state.mode in (HOLD, LAND):
            if self.state.mode == HOLD:
                self._altitude_only()
            else:
                self._no_horizontal()

    def rearm(self) -> None:
        self.active = self.landing = False

    def _altitude_only(self) -> None:
        sp = self.state.sp
        sp.pos[0] = sp.pos[1] = math.nan  # velocity-controlled axes (control.position_control)
        if not math.isfinite(sp.pos[2]):
            pos, _ = self.state.pos_vel()
            sp.pos[2] = pos[2]
        sp.vel = np.array([0.0, 0.0, math.nan])

    def _no_horizontal(self) -> None:
        sp = self.state.sp
        sp.pos[0] = sp.pos[1] = math.nan
        sp.vel[0] = sp.vel[1] = 0.0
