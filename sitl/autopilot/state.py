"""What the parts of the embedded autopilot share: the flight state they read and the set-point the
navigator (or offboard) writes for the position controller.

The commander (``commander.py``), navigator (``navigator.py``), land detector
(``land_detector.py``), failsafe (``failsafe.py``) and offboard (``offboard.py``) each own their
own state and read or write only this shared one; ``autopilot.Autopilot`` wires them together.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.estimator import Estimator
from sitl.autopilot.modes import HOLD, Mode
from sitl.autopilot.params import ParameterStore


def nan3() -> np.ndarray:
    """A 3-vector of NaN (NaN set-point components are not controlled)."""
    return np.full(3, math.nan)


class Setpoint:
    """Position-controller input of the current mode (local NED, SI).

    ``pos``/``vel`` [m, m/s] with NaN for uncontrolled components, ``yaw`` [rad], ``speed_xy`` the
    horizontal speed limit [m/s], ``yaw_rate_ff`` [rad/s] (NaN = none), ``climb_max`` the climb-speed
    limit of this step [m/s] (None = MPC_Z_VEL_MAX_UP). The last two are reset at each 50 Hz step.
    """

    def __init__(self, speed_xy: float) -> None:
        self.pos = nan3()
        self.vel = nan3()
        self.yaw = 0.0
        self.speed_xy = speed_xy
        self.yaw_rate_ff = math.nan
        self.climb_max: float | None = None


class Home:
    """Home position: local NED [m] and geodetic (lat deg, lon deg, alt m AMSL); ``user`` once set by
    a command (then arming does not move it)."""

    def __init__(self) -> None:
        self.ned: np.ndarray | None = None
        self.geo: tuple[float, float, float] | None = None
        self.user = False


class FlightState:
    """The shared state: parameters, estimator, time, arming, mode, landed flag, home, set-point and
    the queue of STATUSTEXT-worthy events."""

    def __init__(self, params: ParameterStore, estimator: Estimator) -> None:
        self.params = params
        self.estimator = estimator
        self.time_us = 0
        self.armed = False
        self.mode: Mode = HOLD
        self.landed = True
        self.home = Home()
        self.sp = Setpoint(params["MPC_XY_CRUISE"])
        self.speed_override: float | None = None  # DO_CHANGE_SPEED [m/s]
        self.events: list[tuple[int, str]] = []

    def event(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT-worthy event (MAV_SEVERITY, text)."""
        self.events.append((severity, text))

    def pos_vel(self) -> tuple[np.ndarray, np.ndarray]:
        """Estimated NED position [m] and velocity [m/s]."""
        return self.estimator.position_velocity()

    def yaw(self) -> float:
        """Estimated yaw [rad] from the attitude quaternion."""
        q, _ = self.estimator.attitude_rates()
        w, x, y, z = q
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def home_ned(self) -> np.ndarray:
        """Home in local NED [m]; before home is set, the current position (or the origin)."""
        if self.home.ned is None:
            pos, _ = self.pos_vel()
            return pos.copy() if np.all(np.isfinite(pos)) else np.zeros(3)
        return self.home.ned

    def set_home_here(self, pos: np.ndarray) -> None:
        """Home at ``pos`` (local NED [m]) once the estimator has a projection."""
        proj = self.estimator.projection
        if proj is not None and np.all(np.isfinite(pos)):
            self.home.ned = pos.copy()
            lat, lon, alt = proj.to_geodetic(*pos)
            self.home.geo = (float(lat), float(lon), float(alt))

    def alt_rel(self) -> float:
        """Altitude above home [m]."""
        pos, _ = self.pos_vel()
        return float(self.home_ned()[2] - pos[2])

    def hold_here(self) -> None:
        """Set-point: hold the current position and yaw."""
        pos, _ = self.pos_vel()
        sp = self.sp
        sp.pos = pos.copy()
        sp.vel = nan3()
        sp.yaw = self.yaw()

    def xy_speed(self) -> float:
        """Horizontal speed of the auto modes [m/s]: DO_CHANGE_SPEED or MPC_XY_CRUISE, at most
        MPC_XY_VEL_MAX."""
        p = self.params
        v = self.speed_override if self.speed_override is not None else p["MPC_XY_CRUISE"]
        return min(v, p["MPC_XY_VEL_MAX"])
