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
def throttle_law_is_linear(exponent: float) -> bool:
    """Whether :func:`throttle_law` of ``exponent`` [-] is the identity (1, or <= 0: unset)."""
    return exponent == 1.0 or exponent <= 0.0


@njit
def throttle_law(throttle: float, exponent: float) -> float:
    """The speed controller's command curve [0..1]: ``throttle ** exponent``.

    With no voltage reference the output voltage is then ``V_out = V_in d^gamma`` (a power law;
    ``gamma = 1`` is the linear averaged PWM). The paper asks for a speed controller whose voltage
    is a nonlinear function of the command; PX4's ``THR_MDL_FAC`` compensates the same curvature of
    real ESC/motor/propeller sets (thrust = (1 - f) u + f u^2).
    """
    if throttle_law_is_linear(exponent) or throttle <= 0.0:
        return throttle
    return throttle**exponent


@njit
def esc_input_power(output_power_w: float, efficiency: float) -> float:
    """Power drawn from the bus [W] for a power delivered to the motor [W] (negative = regenerating)."""
    if output_power_w >= 0.0:
        return output_power_w / efficiency
    return output_power_w * efficiency


# --- the MOSFET bridge: losses of the averaged switching model ------------------------------------
# A sensorless BLDC ESC drives six-step commutation: at any instant two phases conduct, through
# one high-side and one low-side MOSFET in series. The PWM chops the high side at f_sw with
# synchronous rectification (BLHeli "damped light"): in the off part of the period the low-side
# MOSFET of the chopped leg carries the current instead. The motor model is the DC equivalent of the
# conducting phase pair, so its winding current is the current through the two MOSFETs.
ESC_LOSS_EFFICIENCY = 0  # a fixed conversion efficiency (airframe [esc] efficiency)
ESC_LOSS_MOSFET = 1  # conduction + switching + gate + Coss + dead time + quiescent, from a datasheet
MOSFET_DATASHEET_REFERENCE_K = 298.15  # [K] T_J = 25 degC, the datasheet convention of R_DS(on)


@njit
def bridge_conduction_loss(current_rms_sq_a2: float, duty: float, r_ds_on_ohm: float) -> float:
    """Conduction loss [W] of the two conducting legs for a mean-square current [A^2].

    Chopped leg: high side for ``d``, its low side (synchronous rectification) for ``1 - d``;
    the other leg's low side all period. Each is ``R_DS(on) I_rms^2`` weighted by its share:
    ``R (d + (1 - d) + 1) I_rms^2 = 2 R I_rms^2`` whatever the duty.
    """
    if current_rms_sq_a2 <= 0.0:
        return 0.0
    d = 0.0 if duty < 0.0 else (1.0 if duty > 1.0 else duty)
    return r_ds_on_ohm * current_rms_sq_a2 * (d + (1.0 - d) + 1.0)


@njit
def bridge_switching_loss(
    bus_voltage_v: float,
    current_a: float,
    duty: float,
    switching_time_s: float,
    gate_charge_c: float,
    gate_voltage_v: float,
    output_capacitance_f: float,
    dead_time_s: float,
    diode_voltage_v: float,
    pwm_frequency_hz: float,
) -> float:
    """Switching-related losses [W] of the chopped leg per PWM period, times ``f_sw``.

    Hard-switched V-I overlap ``V I (t_r + t_f) / 2``; the two output capacitances charged and
    discharged ``C_oss V^2`` (one ``C V^2 / 2`` per device); both gates driven ``2 Q_g V_gs``;
    the body diode conducting in the two dead times ``V_SD I 2 t_dead``. Nothing is switched at
    duty 0 (bridge off) or 1 (high side held on).
    """
    if duty <= 0.0 or duty >= 1.0 or pwm_frequency_hz <= 0.0:
        return 0.0
    i = current_a if current_a > 0.0 else 0.0
    v = bus_voltage_v if bus_voltage_v > 0.0 else 0.0
    per_period = (
        0.5 * v * i * switching_time_s
        + output_capacitance_f * v * v
        + 2.0 * gate_charge_c * gate_voltage_v
        + diode_voltage_v * i * 2.0 * dead_time_s
    )
    return per_period * pwm_frequency_hz


@njit
def pwm_ripple_peak_to_peak(
    bus_voltage_v: float, duty: float, inductance_h: float, pwm_frequency_hz: float
) -> float:
    """Peak-to-peak PWM ripple [A] of a winding of inductance ``L`` chopped at ``f_sw``.

    In the steady state the winding sees ``V_bus - V_avg = V_bus (1 - d)`` for ``d / f_sw``:
    ``dI = V_bus d (1 - d) / (L f_sw)`` (valid while ``L / R`` is long against the period).
    """
    if duty <= 0.0 or duty >= 1.0 or inductance_h <= 0.0 or pwm_frequency_hz <= 0.0:
        return 0.0
    return bus_voltage_v * duty * (1.0 - duty) / (inductance_h * pwm_frequency_hz)


@njit
def triangle_ripple_mean_square(ripple_peak_to_peak_a: float) -> float:
    """What a triangular ripple of ``dI`` peak to peak [A] adds to the mean square [A^2]: ``dI^2 / 12``
    (``I_rms^2 = I_dc^2 + dI^2 / 12``)."""
    return ripple_peak_to_peak_a * ripple_peak_to_peak_a / 12.0


@njit
def mosfet_resistance_factor(temperature_k: float, coefficient_per_k: float) -> float:
    """``R_DS(on)(T) / R_DS(on)(25 degC)`` [-]: linear in the board temperature, never below 0.2."""
    f = 1.0 + coefficient_per_k * (temperature_k - MOSFET_DATASHEET_REFERENCE_K)
    return f if f > 0.2 else 0.2
