"""Land detector: on the ground or in the air, from the estimate and the thrust set-point (as PX4's
``MulticopterLandDetector``, simplified).

Disarmed, the vehicle is landed as soon as it is still. Armed on the ground, it has taken off once
the controllers fly and it is 0.5 m above home or climbing faster than 0.5 m/s. Armed in the air, it
has landed after ``LANDED_TIME_S`` of low thrust and no motion.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.state import FlightState
from sitl.autopilot.types import MAV_SEVERITY_INFO

LANDED_VZ = 0.3  # [m/s] vertical speed below this ...
LANDED_VXY = 0.5  # [m/s] ... horizontal speed below this ...
LANDED_THRUST = 0.7  # [-] ... and collective below this fraction of the hover thrust ...
LANDED_TIME_S = 1.0  # [s] ... for this long
TAKEOFF_ALT_M = 0.5  # [m] above home: in the air
TAKEOFF_VZ = 0.5  # [m/s] climbing faster than this: in the air


class LandDetector:
    """Writes ``state.landed``; ``landed_since_us`` is the touchdown time (None in the air)."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self.landed_since_us: int | None = None
        self._maybe_landed_us: int | None = None

    def update(self, time_us: int, vel: np.ndarray, flying: bool, thrust: float) -> bool:
        """One 50 Hz step with the estimated NED velocity [m/s], whether the controllers fly and the
        collective thrust set-point [0..1]. Returns True at the step the vehicle took off."""
        s = self.state
        still = abs(vel[2]) < LANDED_VZ and math.hypot(vel[0], vel[1]) < LANDED_VXY
        if not s.armed:
            if not s.landed and still:
                s.landed = True
                self.landed_since_us = time_us
            return False
        if s.landed:
            if flying and (s.alt_rel() > TAKEOFF_ALT_M or vel[2] < -TAKEOFF_VZ):
                s.landed = False
                self._maybe_landed_us = None
                self.landed_since_us = None
                return True
            return False
        if thrust < LANDED_THRUST * s.params["MPC_THR_HOVER"] and still:
            if self._maybe_landed_us is None:
                self._maybe_landed_us = time_us
            elif time_us - self._maybe_landed_us >= LANDED_TIME_S * 1e6:
                s.landed = True
                self.landed_since_us = time_us
                s.event(MAV_SEVERITY_INFO, "Landing detected")
        else:
            self._maybe_landed_us = None
        return False
