"""6-DOF rigid body about a body-fixed reference point that need not be the centre of mass.

The reference point O is the rotor-plane centre, so it stays put when a payload shifts the centre
of mass. With ``c`` the CM offset from O (body FRD), ``a`` the acceleration of O and ``alpha`` the
angular acceleration, both in body axes, Newton-Euler about O reads

    m (a + alpha x c + w x (w x c)) = F
    I_O alpha + w x (I_O w) + m c x a = M_O

which is linear in ``(a, alpha)``: the 6x6 matrix ``[[m 1, -m [c]x], [m [c]x, I_O]]`` is
inverted once per change of mass properties (:func:`mass_matrix_inverse`).
"""

from __future__ import annotations

import numpy as np

from common.jit import njit
from common.rotation import dcm_elements


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix [v]x such that [v]x u = v x u."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def inertia_about_reference(
    mass_kg: float, inertia_cm_kg_m2: np.ndarray, cm_offset_m: np.ndarray
) -> np.ndarray:
    """Parallel-axis theorem: inertia [kg m^2] about O from the inertia about the CM at ``cm_offset_m``."""
    c = np.asarray(cm_offset_m, dtype=float)
    return np.asarray(inertia_cm_kg_m2, dtype=float) + mass_kg * (np.dot(c, c) * np.eye(3) - np.outer(c, c))


def mass_matrix_inverse(mass_kg: float, inertia_ref_kg_m2: np.ndarray, cm_offset_m: np.ndarray) -> np.ndarray:
    """Inverse of the 6x6 Newton-Euler matrix about the reference point (see module docstring).

    ``mass_kg`` [kg], ``inertia_ref_kg_m2`` [kg m^2] about the reference point, ``cm_offset_m`` [m]
    (body FRD).
    """
    c = skew(np.asarray(cm_offset_m, dtype=float))
    m = np.zeros((6, 6))
    m[:3, :3] = mass_kg * np.eye(3)
    m[:3, 3:] = -mass_kg * c
    m[3:, :3] = mass_kg * c
    m[3:, 3:] = inertia_ref_kg_m2
    return np.linalg.inv(m)


@njit
def quaternion_to_dcm(q: np.ndarray) -> np.ndarray:
    """Rotation matrix R [-] (body -> NED) of the unit quaternion ``q`` = (w, x, y, z)."""
    e = dcm_elements(q[0], q[1], q[2], q[3])
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r[i, j] = e[3 * i + j]
    return r


@njit
def quaternion_derivative(q: np.ndarray, omega_frd: np.ndarray) -> np.ndarray:
    """dq/dt [1/s] = 1/2 q (x) (0, omega) for body rates ``omega_frd`` [rad/s]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, qq, r = omega_frd[0], omega_frd[1], omega_frd[2]
    d = np.empty(4)
    d[0] = 0.5 * (-x * p - y * qq - z * r)
    d[1] = 0.5 * (w * p + y * r - z * qq)
    d[2] = 0.5 * (w * qq + z * p - x * r)
    d[3] = 0.5 * (w * r + x * qq - y * p)
    return d


@njit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit
def body_accelerations(
    force_frd: np.ndarray,
    moment_ref_frd: np.ndarray,
    omega_frd: np.ndarray,
    mass_kg: float,
    cm_offset_frd: np.ndarray,
    inertia_ref: np.ndarray,
    minv: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration of O [m/s^2] and angular acceleration [rad/s^2], both body FRD.

    ``force_frd`` [N] and ``moment_ref_frd`` [N m, about O] are the external loads (gravity included
    by the caller); ``inertia_ref`` is 3x3 about O and ``minv`` the 6x6 inverse matrix.
    """
    wxc = cross(omega_frd, cm_offset_frd)
    centripetal = cross(omega_frd, wxc)
    iw = inertia_ref @ omega_frd
    gyro = cross(omega_frd, iw)
    rhs = np.empty(6)
    for k in range(3):
        rhs[k] = force_frd[k] - mass_kg * centripetal[k]
        rhs[3 + k] = moment_ref_frd[k] - gyro[k]
    sol = minv @ rhs
    return sol[:3].copy(), sol[3:].copy()
