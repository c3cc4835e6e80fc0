"""State estimation behind a small interface.

The estimator in use, :class:`GroundTruthEstimator`, takes the state from HIL_STATE_QUATERNION
(which the simulator fills with noise-free ground truth, as PX4's simulator does) and only converts
units and frames: degE7/mm -> local NED [m] about an origin set by the first message, cm/s -> m/s.
HIL_SENSOR and HIL_GPS are kept (GPS fix for the arming check) but not fused. An EKF on HIL_SENSOR
and HIL_GPS can replace it by implementing :class:`Estimator`; the controllers only read
:class:`~sitl.autopilot.types.Estimate`-shaped data through ``attitude_rates()`` (250 Hz, cheap) and
``estimate()`` (50 Hz).

The local projection is the WGS-84 equirectangular tangent plane (same formula as
``vehicle.world.GeodeticOrigin``, duplicated because the autopilot must not import ``vehicle``).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from common.jit import njit
from sitl.autopilot.types import Estimate
from sitl.messages import (
    HSQ_ATTITUDE_QUATERNION,
    HSQ_PITCHSPEED,
    HSQ_ROLLSPEED,
    HSQ_YAWSPEED,
    HilGps,
    HilSensor,
    HilStateQuaternion,
)

_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3


class LocalProjection:
    """Geodetic <-> local NED about an origin (equirectangular on the WGS-84 radii at the origin)."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        self.lat_deg, self.lon_deg, self.alt_m = lat_deg, lon_deg, alt_m
        s = math.sin(math.radians(lat_deg))
        w = 1.0 - _WGS84_E2 * s * s
        self._m = _WGS84_A * (1.0 - _WGS84_E2) / (w * math.sqrt(w))
        self._n = _WGS84_A / math.sqrt(w) * math.cos(math.radians(lat_deg))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        dlon = lon_deg - self.lon_deg
        if dlon > 180.0:
            dlon -= 360.0
        elif dlon < -180.0:
            dlon += 360.0
        return (
            math.radians(lat_deg - self.lat_deg) * self._m,
            math.radians(dlon) * self._n,
            self.alt_m - alt_m,
        )

    def to_geodetic(self, n: float, e: float, d: float) -> tuple[float, float, float]:
        return (
            self.lat_deg + math.degrees(n / self._m),
            self.lon_deg + math.degrees(e / self._n),
            self.alt_m - d,
        )


class Estimator(Protocol):
    """What the autopilot needs from a state estimator."""

    projection: LocalProjection | None
    gps_fix_type: int

    def update(
        self,
        time_us: int,
        hil_sensor: HilSensor | None,
        hil_gps: HilGps | None,
        hil_state: HilStateQuaternion | None,
    ) -> None: ...

    def attitude_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """(quaternion wxyz, body rates FRD [rad/s]) as arrays, valid after the first update."""
        ...

    def position_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(NED position [m], NED velocity [m/s]) as arrays about ``projection``'s origin."""
        ...

    @property
    def valid(self) -> bool: ...

    def estimate(self) -> Estimate: ...


@njit
def attitude_rates_from_hsq(rec: np.ndarray, q: np.ndarray, rates: np.ndarray) -> None:
    """Attitude and body rates from a HIL_STATE_QUATERNION array record (``sitl.messages.HSQ_*``).

    What :meth:`GroundTruthEstimator.update` takes from the record each step, for compiled callers.
    """
    for i in range(4):
        q[i] = rec[HSQ_ATTITUDE_QUATERNION + i]
    rates[0] = rec[HSQ_ROLLSPEED]
    rates[1] = rec[HSQ_PITCHSPEED]
    rates[2] = rec[HSQ_YAWSPEED]


class GroundTruthEstimator:
    """Estimator from HIL_STATE_QUATERNION (ground truth); position work is done only on demand."""

    # between two updates with a record, compiled control ticks may feed the attitude from HIL_STATE_
    # QUATERNION array records through attitude_rates_from_hsq (sitl.embedded); update() then follows
    from_hsq_array = attitude_rates_from_hsq

    def __init__(self) -> None:
        self.projection: LocalProjection | None = None
        self.gps_fix_type = 0
        self.gps_satellites = 0
        self._q = np.array([1.0, 0.0, 0.0, 0.0])
        self._rates = np.zeros(3)
        self._pos = np.full(3, math.nan)
        self._vel = np.zeros(3)
        self._state: HilStateQuaternion | None = None
        self._pos_stale = True
        self.time_us = 0

    @property
    def valid(self) -> bool:
        return self._state is not None

    def update(
        self,
        time_us: int,
        hil_sensor: HilSensor | None,
        hil_gps: HilGps | None,
        hil_state: HilStateQuaternion | None,
    ) -> None:
        self.time_us = time_us
        if hil_gps is not None:
            self.gps_fix_type = hil_gps.fix_type
            self.gps_satellites = hil_gps.satellites_visible
        if hil_state is None:
            return
        self._state = hil_state
        q = hil_state.attitude_quaternion
        self._q[0], self._q[1], self._q[2], self._q[3] = q[0], q[1], q[2], q[3]
        r = self._rates
        r[0], r[1], r[2] = hil_state.rollspeed, hil_state.pitchspeed, hil_state.yawspeed
        self._pos_stale = True

    def attitude_rates(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q, self._rates

    def position_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        s = self._state
        if self._pos_stale and s is not None:
            lat, lon, alt = s.lat * 1e-7, s.lon * 1e-7, s.alt * 1e-3
            if self.projection is None:
                self.projection = LocalProjection(lat, lon, alt)
            self._pos[0], self._pos[1], self._pos[2] = self.projection.to_ned(lat, lon, alt)
            self._vel[0], self._vel[1], self._vel[2] = s.vx * 0.01, s.vy * 0.01, s.vz * 0.01
            self._pos_stale = False
        return self._pos, self._vel

    def estimate(self) -> Estimate:
        pos, vel = self.position_velocity()
        s = self._state
        if s is None:
            return Estimate()
        return Estimate(
            valid=True,
            time_us=s.time_usec,
            position_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
            velocity_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
            lat_deg=s.lat * 1e-7,
            lon_deg=s.lon * 1e-7,
            alt_amsl_m=s.alt * 1e-3,
            quaternion_wxyz=tuple(float(v) for v in self._q),
            rates_frd_rad_s=tuple(float(v) for v in self._rates),
        )
