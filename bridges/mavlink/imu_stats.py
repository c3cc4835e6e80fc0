"""Vibration levels of the IMU samples the autopilot received (the VIBRATION stream).

PX4 (src/modules/mavlink/streams/VIBRATION.hpp) sends ``vehicle_imu_status.accel_vibration_metric``:
a low-passed magnitude of the change of the accelerometer reading between samples [m/s^2], and the
clipping counters of the accelerometers. The same metric here, per axis: the RMS of the
sample-to-sample change of each axis since the last VIBRATION, over sqrt(2) (the standard deviation
of white noise), plus the samples beyond the accelerometer range (PX4 default 16 g).
"""

from __future__ import annotations

import math
from typing import Any

ACCEL_RANGE_M_S2 = 16.0 * 9.80665  # [m/s^2] clipping threshold


class ImuStats:
    """Accumulates HIL_SENSOR accelerations between VIBRATION messages."""

    def __init__(self) -> None:
        self._last: tuple[float, float, float] | None = None
        self._sum_sq = [0.0, 0.0, 0.0]
        self._n = 0
        self.clipping = [0, 0, 0]  # cumulative, as PX4 reports them

    def add(self, hil_sensor: Any) -> None:
        """One IMU sample (m/s^2 in ``xacc``/``yacc``/``zacc``)."""
        a = (float(hil_sensor.xacc), float(hil_sensor.yacc), float(hil_sensor.zacc))
        if not all(math.isfinite(v) for v in a):
            return
        for k in range(3):
            if abs(a[k]) >= ACCEL_RANGE_M_S2:
                self.clipping[k] += 1
        if self._last is not None:
            for k in range(3):
                d = a[k] - self._last[k]
                self._sum_sq[k] += d * d
            self._n += 1
        self._last = a

    def take(self) -> tuple[float, float, float]:
        """Vibration [m/s^2] per axis since the last call (0 without samples)."""
        if self._n == 0:
            return (0.0, 0.0, 0.0)
        out = tuple(math.sqrt(s / self._n / 2.0) for s in self._sum_sq)
        self._sum_sq = [0.0, 0.0, 0.0]
        self._n = 0
        return out  # type: ignore[return-value]
