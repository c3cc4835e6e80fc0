"""ODOMETRY: local NED position, attitude, body-frame velocity and rates (on request; PX4 streams it
only on onboard links)."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "ODOMETRY"
MSG_ID = 331
DEFAULT_RATE_HZ = 0
MAV_ESTIMATOR_TYPE_NAIVE = 1  # the pass-through estimator (sitl/autopilot/estimator.py)


def build(t: Any) -> Any:
    e = t.est
    if not getattr(e, "valid", False):
        return None
    w, x, y, z = (float(c) for c in e.quaternion_wxyz)
    # NED -> body: the transpose of the body -> NED rotation of q
    r = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    v = e.velocity_ned_m_s
    vb = [sum(r[i][k] * v[i] for i in range(3)) for k in range(3)]
    pose_cov = [math.nan] + [0.0] * 20  # first element NaN: covariance unknown (common.xml)
    vel_cov = list(pose_cov)
    pv = getattr(e, "position_var", (math.nan,) * 3)
    if math.isfinite(pv[0]):
        # upper-right triangles of the 6x6 (x, y, z, roll, pitch, yaw) matrices: the diagonals at
        # 0, 6, 11, 15, 18, 20; velocity: NED variances as a bound of the body-frame ones
        pose_cov = _diag21((*pv, *e.attitude_var))
        vmax = max(e.velocity_var)
        vel_cov = _diag21((vmax, vmax, vmax, *e.attitude_var))
    quality = 100 if getattr(e, "status_flags", -1) != 0 else 0
    return mavlink2.MAVLink_odometry_message(
        t.time_us, mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD, *e.position_ned_m,
        [w, x, y, z], *vb, *e.rates_frd_rad_s, pose_cov, vel_cov, 0,
        getattr(e, "estimator_type", MAV_ESTIMATOR_TYPE_NAIVE), quality,
    )  # fmt: skip


def _diag21(d: tuple[float, ...]) -> list[float]:
    """The 21-element upper-right triangle (row-major) of a 6x6 diagonal matrix."""
    out = [0.0] * 21
    k = 0
    for i in range(6):
        out[k] = float(d[i])
        k += 6 - i
    return out
