"""Rotor aerodynamics: thrust and drag torque of one propeller (static, no inflow correction)."""

from __future__ import annotations

from common.jit import njit


@njit
def rotor_thrust(speed_rad_s: float, k_linear: float, k_quadratic: float) -> float:
    """Thrust [N] along the rotor axis: ``T = k1 w + k2 w^2`` for ``w`` >= 0 [rad/s].

    A physical propeller has ``k1 = 0``; the linear term exists for the paper's eq. 8 (``f = K_f w``).
    """
    if speed_rad_s <= 0.0:
        return 0.0
    return (k_linear + k_quadratic * speed_rad_s) * speed_rad_s


@njit
def rotor_drag_torque(speed_rad_s: float, k_torque: float) -> float:
    """Aerodynamic drag torque [N m] resisting the spin: ``Q = k_Q w^2`` (paper eq. 15)."""
    if speed_rad_s <= 0.0:
        return 0.0
    return k_torque * speed_rad_s * speed_rad_s
