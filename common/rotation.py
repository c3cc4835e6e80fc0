"""Rotation of a unit quaternion, shared by the vehicle's physics and the autopilot's estimator.

Both need the same nine numbers at every step; they live here, below both packages, so that the
estimator (which, as PX4's EKF2, knows nothing of the simulated vehicle) does not import the
vehicle's model. Imports nothing of the project but the jit switch (``common/``).
"""

from __future__ import annotations

from common.jit import njit


@njit
def dcm_elements(
    qw: float, qx: float, qy: float, qz: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Elements ``(r00, r01, r02, r10, ..., r22)`` of R (body -> NED), row-major, of the unit
    quaternion (w, x, y, z) [-]. Returned as scalars so that the hot paths allocate nothing."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz),
        2.0 * (qx * qy - qw * qz),
        2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz),
        1.0 - 2.0 * (qx * qx + qz * qz),
        2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy),
        2.0 * (qy * qz + qw * qx),
        1.0 - 2.0 * (qx * qx + qy * qy),
    )
