"""The DC bus: one node fed by the battery, loaded by ESCs and the DC/DC converter."""

from __future__ import annotations

import math

from common.jit import njit


@njit
def bus_voltage(
    emf_v: float, series_resistance_ohm: float, constant_power_w: float, conductance_s: float, source_a: float
) -> float:
    """Bus voltage [V] of a source ``emf - R i`` feeding constant-power, resistive and current loads.

    Solves ``V = E - R (P / V + G V + I)`` for the upper (stable) root:
    ``(1 + R G) V^2 - (E - R I) V + R P = 0``. When the pack cannot deliver the power
    (negative discriminant) the bus collapses to the voltage of maximum power transfer.
    """
    e = emf_v - series_resistance_ohm * source_a
    if series_resistance_ohm <= 0.0:
        return emf_v
    a = 1.0 + series_resistance_ohm * conductance_s
    disc = e * e - 4.0 * a * series_resistance_ohm * constant_power_w
    if disc < 0.0:
        disc = 0.0
    v = (e + math.sqrt(disc)) / (2.0 * a)
    if v < 0.0:
        return 0.0
    return v
