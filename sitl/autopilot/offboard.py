"""Offboard control: the latest set-point a companion computer streamed (position, velocity or
attitude + thrust) and whether the stream is alive (younger than COM_OF_LOSS_T).

A set-point that is not finite is refused (the returned text says why) and never replaces the last
good one, nor refreshes the stream's age: a client that streams only bad set-points loses offboard
after COM_OF_LOSS_T, as PX4 does (the MAVLink edge already refuses them; this is the last line)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sitl.autopilot.state import Setpoint, nan3


class Offboard:
    """The streamed set-point; ``kind`` is "", "position", "velocity" or "attitude"."""

    def __init__(self) -> None:
        self.kind = ""
        self.pos = nan3()
        self.vel = nan3()
        self.yaw = math.nan
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.thrust = 0.0
        self.time_us: int | None = None  # of the last set-point

    def position_ned(self, time_us: int, north_m: float, east_m: float, down_m: float, yaw_rad: float) -> str:
        """Position set-point [m, NED] and yaw [rad] (NaN = keep), received at ``time_us``; returns
        the refusal ("" = taken)."""
        if not (math.isfinite(north_m) and math.isfinite(east_m) and math.isfinite(down_m)) or math.isinf(
            yaw_rad
        ):
            return "Offboard position setpoint refused: not finite, holding the last one"
        self.kind = "position"
        self.pos = np.array([north_m, east_m, down_m], dtype=float)
        self.yaw = yaw_rad
        self.time_us = time_us
        return ""

    def velocity_ned(self, time_us: int, vn_m_s: float, ve_m_s: float, vd_m_s: float, yaw_rad: float) -> str:
        """Velocity set-point [m/s, NED] and yaw [rad] (NaN = keep), received at ``time_us``; returns
        the refusal ("" = taken)."""
        if not (math.isfinite(vn_m_s) and math.isfinite(ve_m_s) and math.isfinite(vd_m_s)) or math.isinf(
            yaw_rad
        ):
            return "Offboard velocity setpoint refused: not finite, holding the last one"
        self.kind = "velocity"
        self.vel = np.array([vn_m_s, ve_m_s, vd_m_s], dtype=float)
        self.yaw = yaw_rad
        self.time_us = time_us
        return ""

    def attitude(self, time_us: int, q_wxyz: Sequence[float], thrust: float) -> str:
        """Attitude (w, x, y, z; normalised here) and collective thrust [0..1] set-point; returns the
        refusal ("" = taken)."""
        q = np.asarray(q_wxyz, dtype=float)
        nq = float(np.linalg.norm(q))
        if q.shape != (4,) or not math.isfinite(nq) or not nq > 0.0 or not 0.0 <= thrust <= 1.0:
            return "Attitude setpoint refused: q must be 4 numbers, thrust 0..1"
        self.kind = "attitude"
        self.q = q / nq
        self.thrust = float(thrust)
        self.time_us = time_us
        return ""

    def alive(self, time_us: int, timeout_s: float) -> bool:
        """A set-point arrived within ``timeout_s`` [s] (COM_OF_LOSS_T) before ``time_us``."""
        return self.time_us is not None and time_us - self.time_us <= timeout_s * 1e6

    def apply(self, sp: Setpoint) -> None:
        """Write a position or velocity set-point and the yaw into ``sp`` (attitude bypasses it)."""
        if self.kind == "position":
            sp.pos = self.pos.copy()
            sp.vel = nan3()
        elif self.kind == "velocity":
            sp.pos = nan3()
            sp.vel = self.vel.copy()
        if math.isfinite(self.yaw):
            sp.yaw = self.yaw
