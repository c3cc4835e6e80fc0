"""Averaged-PWM electronic speed controller."""

from __future__ import annotations

from common.jit import njit


@njit
def esc_duty(
    throttle: float, bus_voltage_v: float, reference_voltage_v: float, armed: float, brownout_voltage_v: float
) -> float:
    """PWM duty [0..1] for a throttle command [0..1].

    With ``reference_voltage_v > 0`` this is the paper's speed controller: the motor voltage is
    ``throttle * V_ref`` whatever the bus does, i.e. duty ``throttle * V_ref / V_bus``. Disarmed or
    below the brown-out voltage the bridge is off (duty 0, windings open).
    """
    if armed < 0.5 or bus_voltage_v < brownout_voltage_v or bus_voltage_v <= 0.0:
        return 0.0
    d = throttle
    if reference_voltage_v > 0.0:
        d = throttle * reference_voltage_v / bus_voltage_v
    if d < 0.0:
        return 0.0
    if d > 1.0:
        return 1.0
    return d


@njit
def esc_input_power(output_power_w: float, efficiency: float) -> float:
    """Power drawn from the bus [W] for a power delivered to the motor [W] (negative = regenerating)."""
    if output_power_w >= 0.0:
        return output_power_w / efficiency
    return output_power_w * efficiency
