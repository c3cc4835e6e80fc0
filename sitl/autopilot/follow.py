"""Follow-me: AUTO FOLLOW_TARGET (4/8) from FOLLOW_TARGET messages, as PX4 v1.16's
FlightTaskAutoFollowTarget (src/modules/flight_mode_manager/tasks/AutoFollowTarget, its
follow_target_params.c).

The vehicle keeps FLW_TGT_DST [m] from the target at FLW_TGT_FA [deg] from the target's course
(180 = behind, 0 = in front, 90 = right), FLW_TGT_HT [m] above home (FLW_TGT_ALT_M 0, 2D; 2 tracks
the target's altitude + FLW_TGT_HT; 1, terrain, is flat here and equals 0), faces the target, and
flies with the target's velocity as feed-forward. Target positions are smoothed with FLW_TGT_RS
(0..1, lower = more responsive: the weight of the previous estimate). Without a target for
TARGET_TIMEOUT_S the vehicle holds where it is (PX4 holds too). Simplification, stated: PX4 moves
along the orbit around the target at most FLW_TGT_MAX_VEL when the follow angle changes; here the
set-point moves directly (the angle is fixed during a flight).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.state import FlightState, nan3
from sitl.autopilot.types import MAIN_AUTO, MAV_SEVERITY_INFO

SUB_FOLLOW_TARGET = 8
FOLLOW_TARGET = (MAIN_AUTO, SUB_FOLLOW_TARGET)
TARGET_TIMEOUT_S = 1.5  # [s] PX4 TARGET_TIMEOUT_S in FlightTaskAutoFollowTarget.hpp
MIN_COURSE_SPEED_M_S = 0.5  # [m/s] below this the target's course is kept from before


class FollowMe:
    """The target estimate and the FOLLOW_TARGET set-point."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self.target: np.ndarray | None = None  # local NED [m], smoothed
        self.target_vel = np.zeros(3)
        self.target_alt_amsl = math.nan
        self.course = 0.0  # [rad] of the target's horizontal velocity
        self.time_us: int | None = None
        self._lost_told = False

    def on_target(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float, vel_ned: tuple[float, float, float]
    ) -> bool:
        """A FOLLOW_TARGET report; False when it cannot be placed (no position estimate yet)."""
        proj = self.state.estimator.projection
        if proj is None or not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return False
        alt = alt_amsl_m if math.isfinite(alt_amsl_m) else proj.alt_m
        pos = np.array(proj.to_ned(lat_deg, lon_deg, alt), dtype=float)
        vel = np.array([v if math.isfinite(v) else 0.0 for v in vel_ned], dtype=float)
        rs = self.state.params["FLW_TGT_RS"]
        if self.target is None or self.time_us is None:
            self.target = pos
        else:
            self.target = rs * self.target + (1.0 - rs) * pos
        self.target_vel = vel
        self.target_alt_amsl = float(alt)
        if math.hypot(vel[0], vel[1]) > MIN_COURSE_SPEED_M_S:
            self.course = math.atan2(vel[1], vel[0])
        self.time_us = self.state.time_us
        self._lost_told = False
        return True

    def step(self, pos: np.ndarray) -> None:
        """The 50 Hz set-point of FOLLOW_TARGET."""
        s, p, sp = self.state, self.state.params, self.state.sp
        fresh = self.time_us is not None and s.time_us - self.time_us <= TARGET_TIMEOUT_S * 1e6
        if not fresh or self.target is None:
            if not self._lost_told and self.time_us is not None:
                s.event(MAV_SEVERITY_INFO, "Follow target lost: holding")
                self._lost_told = True
            sp.vel = nan3()
            return
        dt = (s.time_us - self.time_us) * 1e-6
        t = self.target + self.target_vel * dt  # predicted to now
        angle = self.course + math.radians(p["FLW_TGT_FA"])
        d = p["FLW_TGT_DST"]
        n, e = t[0] + d * math.cos(angle), t[1] + d * math.sin(angle)
        home = s.home_ned()
        if int(p["FLW_TGT_ALT_M"]) == 2:
            down = float(t[2]) - p["FLW_TGT_HT"]
        else:
            down = float(home[2]) - p["FLW_TGT_HT"]
        sp.pos = np.array([n, e, down])
        sp.vel = np.array([self.target_vel[0], self.target_vel[1], math.nan])
        dn, de = t[0] - pos[0], t[1] - pos[1]
        if math.hypot(dn, de) > 1.0:
            sp.yaw = math.atan2(de, dn)
        sp.speed_xy = p["MPC_XY_VEL_MAX"]
