"""Buck DC/DC converter to the avionics rail: averaged model and switched model.

Averaged: ``V_out = D V_in`` with the duty either fixed (the paper's 0.4) or regulated
(``D = V_set / V_in``); the input draws ``P_out / eta``.

Switched: ideal switch and freewheel diode, inductor L (with its resistance), output capacitor C.
With the switch on the inductor sees ``V_in - V_C``; off, the diode clamps the switch node to 0 and
the current can fall to zero (discontinuous conduction). The bus then sees the pulsed current
``s i_L``, which is the ripple of the paper's Fig. 29.
"""

from __future__ import annotations

from common.jit import njit


@njit
def converter_duty(input_voltage_v: float, fixed_duty: float, set_voltage_v: float) -> float:
    """Duty [0..1]: ``fixed_duty`` when > 0, else regulated ``V_set / V_in`` (saturating at 1)."""
    if fixed_duty > 0.0:
        return fixed_duty
    if input_voltage_v <= set_voltage_v:
        return 1.0
    return set_voltage_v / input_voltage_v


@njit
def averaged_input_load(
    fixed_duty: float,
    set_voltage_v: float,
    efficiency: float,
    load_power_w: float,
    load_resistance_ohm: float,
) -> tuple[float, float]:
    """The averaged converter as seen from the bus: ``(constant power [W], conductance [S])``.

    Regulated: the rail is at V_set, so every load is a constant power ``P_out / eta``.
    Fixed duty D: constant-power loads stay constant; a resistor R on the rail becomes a
    conductance ``D^2 / (R eta)`` on the bus.
    """
    p_const = load_power_w / efficiency
    g = 0.0
    if load_resistance_ohm > 0.0:
        if fixed_duty > 0.0:
            g = fixed_duty * fixed_duty / (load_resistance_ohm * efficiency)
        else:
            p_const += set_voltage_v * set_voltage_v / (load_resistance_ohm * efficiency)
    return p_const, g


@njit
def rail_load_current(
    rail_voltage_v: float, load_power_w: float, load_resistance_ohm: float, nominal_voltage_v: float
) -> float:
    """Current [A] of the avionics loads at ``rail_voltage_v``.

    Constant-power loads below half the nominal rail voltage behave as the resistor they would be
    at that point (their regulators drop out), which keeps start-up from an empty capacitor finite.
    """
    i = 0.0
    if load_resistance_ohm > 0.0 and rail_voltage_v > 0.0:
        i += rail_voltage_v / load_resistance_ohm
    if load_power_w > 0.0 and rail_voltage_v > 0.0:
        v_knee = 0.5 * nominal_voltage_v
        if rail_voltage_v >= v_knee:
            i += load_power_w / rail_voltage_v
        else:
            i += load_power_w * rail_voltage_v / (v_knee * v_knee)
    return i


@njit
def switched_substep(
    inductor_current_a: float,
    capacitor_voltage_v: float,
    switch_on: bool,
    input_voltage_v: float,
    inductance_h: float,
    capacitance_f: float,
    inductor_resistance_ohm: float,
    load_current_a: float,
    dt_s: float,
) -> tuple[float, float]:
    """One semi-implicit Euler substep of the switched buck: returns ``(i_L [A], v_C [V])``."""
    v_switch = input_voltage_v if switch_on else 0.0
    di = (v_switch - capacitor_voltage_v - inductor_resistance_ohm * inductor_current_a) / inductance_h
    i_l = inductor_current_a + di * dt_s
    if i_l < 0.0:  # the freewheel diode blocks reverse current: discontinuous conduction
        i_l = 0.0
    v_c = capacitor_voltage_v + (i_l - load_current_a) / capacitance_f * dt_s
    if v_c < 0.0:
        v_c = 0.0
    return i_l, v_c
