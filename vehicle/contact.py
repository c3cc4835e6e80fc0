"""Ground contact: a flat, rigid ground plane at z = 0 (NED, so altitude = -z).

The vehicle rests on it, takes off from it when its thrust exceeds its weight, and a fall ends on
it with the touchdown speed recorded. The contact is inelastic with full friction: on the ground
the velocity and body rates are zero and the airframe sits level on its legs (yaw kept). Nothing
ever goes below ground.
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import njit
from vehicle.layout import A_IMPACT, A_IMPACT_N, A_ON_GROUND, X_OMEGA, X_POS, X_QUAT, X_VEL


@njit
def touchdown_speed(z0: float, vel0: np.ndarray, vel1: np.ndarray, dt: float) -> float:
    """Speed [m/s] at the instant the reference point reaches z = 0 during a step of ``dt`` [s].

    ``z0`` [m] is the start height (NED, < 0 above ground), ``vel0``/``vel1`` [m/s, NED] the
    velocities at the start and end of the step; the vertical acceleration is taken as constant.
    """
    a_z = (vel1[2] - vel0[2]) / dt
    vz_sq = vel0[2] * vel0[2] - 2.0 * a_z * z0
    vz = math.sqrt(vz_sq) if vz_sq > 0.0 else 0.0
    return math.sqrt(vel0[0] * vel0[0] + vel0[1] * vel0[1] + vz * vz)


@njit
def resolve_ground_contact(x: np.ndarray, aux: np.ndarray, x_start: np.ndarray, dt: float) -> None:
    """Project the state after a step onto the ground if it went through it (in place).

    ``x_start`` is the state at the start of the step of ``dt`` [s] (for the touchdown speed).
    """
    if x[X_POS + 2] < 0.0:
        aux[A_ON_GROUND] = 0.0
        return
    if aux[A_ON_GROUND] < 0.5:
        aux[A_IMPACT] = touchdown_speed(
            x_start[X_POS + 2], x_start[X_VEL : X_VEL + 3], x[X_VEL : X_VEL + 3], dt
        )
        aux[A_IMPACT_N] += 1.0
    aux[A_ON_GROUND] = 1.0
    x[X_POS + 2] = 0.0
    for j in range(3):
        x[X_VEL + j] = 0.0
        x[X_OMEGA + j] = 0.0
    w, qx, qy, qz = x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3]
    yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    x[X_QUAT] = math.cos(0.5 * yaw)
    x[X_QUAT + 1] = 0.0
    x[X_QUAT + 2] = 0.0
    x[X_QUAT + 3] = math.sin(0.5 * yaw)
