"""Stick input (MANUAL_CONTROL): the POSCTL, ALTCTL and STABILIZED modes, and the RC / data-link loss
failsafes.

Sticks, normalised as PX4 reads MANUAL_CONTROL (src/modules/mavlink/mavlink_receiver.cpp
``handle_message_manual_control``: x, y, r / 1000 in -1..1, z / 1000 in 0..1; PX4 maps x pitch
forward, y roll right, z throttle, r yaw right):

- POSCTL (3/0, FlightTaskManualPosition): x/y a horizontal velocity in the heading frame up to
  MPC_VEL_MANUAL, throttle a climb/descent rate (0.5 = hold, MPC_HOLD_DZ dead zone) up to
  MPC_Z_VEL_MAX_UP/DN, r a yaw rate up to MPC_MAN_Y_MAX; sticks centred: the position is held.
- ALTCTL (2/0, FlightTaskManualAltitude): x/y tilt up to MPC_MAN_TILT_MAX, the altitude held as in
  POSCTL, yaw rate from r.
- STABILIZED (7/0, mc_att_control manual): x/y tilt, throttle straight to the collective thrust
  (MPC_THR_CURVE 0: stick 0.5 = MPC_THR_HOVER, 0 = MPC_MANTHR_MIN, 1 = MPC_THR_MAX), yaw rate.
  On the ground a manual mode lifts off once the throttle is above the middle (PX4's takeoff
  detection in manual modes).

Failsafes (src/modules/commander/commander_params.c, failsafe/framework): the RC is lost when
MANUAL_CONTROL stops for COM_RC_LOSS_T [s] after it had been received; in flight that triggers
NAV_RCL_ACT (1 hold, 2 return, 3 land, 5 terminate, 6 disarm) unless COM_RCL_EXCEPT exempts the
mode (bit 0 mission, 1 hold, 2 offboard) or COM_RC_IN_MODE is 4 (no stick input). The data link
is lost when no ground-station HEARTBEAT arrives for COM_DL_LOSS_T [s] after one had; in flight
that triggers NAV_DLL_ACT (0 off: the default, as PX4). A regained link clears the flag (the
vehicle stays in the failsafe mode, as PX4 does until the pilot changes mode).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.control import thrust_to_attitude
from sitl.autopilot.modes import HOLD, LAND, MISSION, OFFBOARD, RTL, Mode
from sitl.autopilot.state import FlightState, nan3
from sitl.autopilot.types import (
    MAIN_ALTCTL,
    MAIN_POSCTL,
    MAIN_STABILIZED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
)

POSCTL: Mode = (MAIN_POSCTL, 0)
ALTCTL: Mode = (MAIN_ALTCTL, 0)
STABILIZED: Mode = (MAIN_STABILIZED, 0)
MANUAL_MODES = (POSCTL, ALTCTL, STABILIZED)
TAKEOFF_THROTTLE = 0.65  # [-] throttle stick that lifts a landed vehicle off in a manual mode
# failsafe actions (NAV_RCL_ACT / NAV_DLL_ACT)
ACT_HOLD, ACT_RETURN, ACT_LAND, ACT_TERMINATE, ACT_DISARM = 1, 2, 3, 5, 6
_ACTION_MODE = {ACT_HOLD: HOLD, ACT_RETURN: RTL, ACT_LAND: LAND}
_EXCEPT_BITS = {MISSION: 1, HOLD: 2, OFFBOARD: 4}  # COM_RCL_EXCEPT


def _dead(v: float, dz: float) -> float:
    """A stick value with PX4's dead zone (rescaled so that the output still reaches +-1)."""
    if abs(v) <= dz:
        return 0.0
    return math.copysign((abs(v) - dz) / (1.0 - dz), v)


class ManualControl:
    """The latest stick input and the manual modes' set-points."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self.x = self.y = self.r = 0.0
        self.z = 0.5
        self.time_us: int | None = None  # sim time of the last MANUAL_CONTROL
        self.rc_lost = False
        self.gcs_time_us: int | None = None  # sim time of the last ground-station HEARTBEAT
        self.link_lost = False
        self._hold: np.ndarray | None = None  # the position (POSCTL) / altitude held with centred sticks
        self._yaw = 0.0

    # ------------------------------------------------------------------ input
    def input(self, x: float, y: float, z: float, r: float) -> None:
        """Sticks: x, y, r in -1..1, z in 0..1 (values outside are clamped)."""
        self.x, self.y, self.r = (max(-1.0, min(1.0, float(v))) for v in (x, y, r))
        self.z = max(0.0, min(1.0, float(z)))
        self.time_us = self.state.time_us
        if self.rc_lost:
            self.rc_lost = False
            self.state.event(MAV_SEVERITY_INFO, "Manual control regained")

    def gcs_heartbeat(self) -> None:
        """A ground-station HEARTBEAT arrived."""
        self.gcs_time_us = self.state.time_us
        if self.link_lost:
            self.link_lost = False
            self.state.event(MAV_SEVERITY_INFO, "Data link regained")

    def alive(self) -> bool:
        """Stick input younger than COM_RC_LOSS_T."""
        t = self.time_us
        return t is not None and self.state.time_us - t <= self.state.params["COM_RC_LOSS_T"] * 1e6

    # ------------------------------------------------------------------ modes
    def enter(self, mode: Mode) -> None:
        """Entering a manual mode: hold where the vehicle is until the sticks move."""
        s = self.state
        s.hold_here()
        self._hold = s.sp.pos.copy()
        self._yaw = s.yaw()

    def takeoff_wanted(self) -> bool:
        return self.z > TAKEOFF_THROTTLE

    def step(self, mode: Mode, pos: np.ndarray, dt: float) -> bool:
        """The set-point of ``mode`` at 50 Hz; True when the vehicle must fly even if landed."""
        s, p, sp = self.state, self.state.params, self.state.sp
        if self._hold is None:
            self.enter(mode)
        yaw_rate = _dead(self.r, p["MPC_HOLD_DZ"]) * math.radians(p["MPC_MAN_Y_MAX"])
        if yaw_rate != 0.0 or s.landed:
            self._yaw = s.yaw() if s.landed else self._yaw + yaw_rate * dt
        sp.yaw = math.atan2(math.sin(self._yaw), math.cos(self._yaw))
        sp.yaw_rate_ff = yaw_rate if yaw_rate != 0.0 else math.nan
        # vertical: climb rate from the throttle (POSCTL, ALTCTL), hold the altitude at centre
        climb = _dead(2.0 * (self.z - 0.5), p["MPC_HOLD_DZ"])
        vz = -climb * (p["MPC_Z_VEL_MAX_UP"] if climb > 0 else p["MPC_Z_VEL_MAX_DN"])
        if vz != 0.0 or s.landed:
            self._hold[2] = pos[2]
            sp.pos[2], sp.vel[2] = math.nan, vz
        else:
            sp.pos[2], sp.vel[2] = self._hold[2], math.nan
        if mode == POSCTL:
            fwd, right = _dead(self.x, p["MPC_HOLD_DZ"]), _dead(self.y, p["MPC_HOLD_DZ"])
            if fwd != 0.0 or right != 0.0 or s.landed:
                c, si = math.cos(sp.yaw), math.sin(sp.yaw)
                vmax = p["MPC_VEL_MANUAL"]
                sp.vel[0], sp.vel[1] = vmax * (c * fwd - si * right), vmax * (si * fwd + c * right)
                sp.pos[0], sp.pos[1] = math.nan, math.nan
                self._hold[0], self._hold[1] = pos[0], pos[1]
            else:
                sp.pos[0], sp.pos[1] = self._hold[0], self._hold[1]
                sp.vel[0], sp.vel[1] = math.nan, math.nan
            sp.speed_xy = p["MPC_VEL_MANUAL"]
        else:  # ALTCTL / STABILIZED: no horizontal position control; tilt from the sticks (attitude())
            sp.pos[0] = sp.pos[1] = math.nan
            sp.vel[0] = sp.vel[1] = 0.0
        return not s.landed or self.takeoff_wanted()

    def attitude(self, mode: Mode, q_sp: np.ndarray, thrust: float) -> float:
        """ALTCTL / STABILIZED: replace the controller's attitude by the sticks' tilt (heading kept);
        returns the collective (ALTCTL: the altitude controller's vertical thrust over cos tilt)."""
        p, sp = self.state.params, self.state.sp
        tilt_max = math.radians(p["MPC_MAN_TILT_MAX"])
        pitch = -self.x * tilt_max  # stick forward: nose down
        roll = self.y * tilt_max
        # thrust direction (-z body) of roll/pitch in the heading frame: (-sin p cos r, sin r, -cos p cos r)
        c, s = math.cos(sp.yaw), math.sin(sp.yaw)
        fx, fy = -math.sin(pitch) * math.cos(roll), math.sin(roll)
        fz = math.cos(pitch) * math.cos(roll)
        tilt_cos = max(fz, 0.2)
        if mode == STABILIZED:
            z, hover = self.z, p["MPC_THR_HOVER"]
            lo, hi = p["MPC_MANTHR_MIN"], p["MPC_THR_MAX"]
            collective = lo + (hover - lo) * z / 0.5 if z < 0.5 else hover + (hi - hover) * (z - 0.5) / 0.5
        else:
            collective = min(p["MPC_THR_MAX"], thrust / tilt_cos)
        tx, ty = c * fx - s * fy, s * fx + c * fy
        thrust_to_attitude(tx * collective, ty * collective, -fz * collective, sp.yaw, q_sp)
        return collective

    # ------------------------------------------------------------------ failsafes
    def check_links(self, flying: bool) -> tuple[int, str] | None:
        """(action, event text) of a link just lost in flight, else None (NAV_RCL_ACT / NAV_DLL_ACT)."""
        s, p = self.state, self.state.params
        out = None
        if (
            not self.rc_lost
            and self.time_us is not None
            and p["COM_RC_IN_MODE"] != 4
            and s.time_us - self.time_us > p["COM_RC_LOSS_T"] * 1e6
        ):
            self.rc_lost = True
            exempt = int(p["COM_RCL_EXCEPT"]) & _EXCEPT_BITS.get(s.mode, 0)
            s.event(MAV_SEVERITY_CRITICAL, "Manual control lost")
            if flying and not exempt:
                out = (int(p["NAV_RCL_ACT"]), "Failsafe: manual control lost")
        if (
            not self.link_lost
            and self.gcs_time_us is not None
            and s.time_us - self.gcs_time_us > p["COM_DL_LOSS_T"] * 1e6
        ):
            self.link_lost = True
            s.event(MAV_SEVERITY_CRITICAL, "Data link lost")
            if flying and p["NAV_DLL_ACT"] != 0 and out is None:
                out = (int(p["NAV_DLL_ACT"]), "Failsafe: data link lost")
        return out

    @staticmethod
    def action_mode(action: int) -> Mode | None:
        """The mode a failsafe action switches to (None: terminate / disarm, or unknown)."""
        return _ACTION_MODE.get(action)


__all__ = ["ALTCTL", "MANUAL_MODES", "POSCTL", "STABILIZED", "ManualControl", "nan3"]
