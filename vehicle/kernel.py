"""The compiled physics step: battery -> bus -> ESCs -> motors -> rotors -> rigid body -> ground.

One call of :func:`step_many` advances the whole coupled system by ``n`` physics steps without
returning to Python. Each step is split in two parts that suit their dynamics:

1. **Electrical** (stiff, fast): the bus voltage is solved algebraically from the battery EMF and
   the loads, the motor currents advance with the exact RL solution, battery RC branches and the
   switched converter advance with ``n_sub`` substeps (1 unless the switched converter is on).
   Energy accumulators are updated from the same quantities, so the bookkeeping closes.
2. **Mechanical** (smooth): RK4 over the rigid body and the rotor speeds with the step-average
   motor torques held, then ground contact.

The layouts of ``x`` (state), ``p`` (parameters), ``rot`` (rotor table) and ``aux`` (outputs and
inputs such as the throttle) are declared in :mod:`vehicle.layout`. The battery model ``external``
(an imported FMU, ``bridges/fmi``) needs no code here: its EMF comes through
``open_circuit_voltage`` like the ideal source's.
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import njit
from powertrain.battery import (
    BATTERY_IDEAL,
    BATTERY_SHEPHERD,
    BATTERY_THEVENIN,
    open_circuit_voltage,
    rc_branch_derivative,
    state_of_charge,
)
from powertrain.bus import bus_voltage
from powertrain.dcdc import averaged_input_load, converter_duty, rail_load_current, switched_substep
from powertrain.esc import (
    ESC_LOSS_MOSFET,
    bridge_conduction_loss,
    bridge_switching_loss,
    esc_duty,
    esc_input_power,
    mosfet_resistance_factor,
    pwm_ripple_peak_to_peak,
    throttle_law,
    throttle_law_is_linear,
    triangle_ripple_mean_square,
)
from powertrain.motor import friction_torque, ideal_motor_torque, rl_decay, rl_exact_step_decay
from powertrain.thermal import (
    MAX_TEMPERATURE_RISE_K,
    arrhenius_factor,
    capacity_fraction,
    convective_conductance,
    copper_resistance_factor,
    entropic_heat,
    magnet_flux_factor,
    rotor_wash_speed,
    uniform_table,
    usable_soc,
)
from vehicle.contact import resolve_ground_contact
from vehicle.layout import (
    A_ACC,
    A_ALT_MAX,
    A_BAT_HEAT,
    A_BROWNOUT,
    A_CAP_DEV,
    A_CUT,
    A_DT_BAT_MAX,
    A_DT_MOT_MAX,
    A_DUTY,
    A_ESC_DROP_N,
    A_ESC_DROP_T,
    A_FCELL_V,
    A_IBAT,
    A_IESC,
    A_IMOT,
    A_KE_DEV,
    A_LOW_T,
    A_OCV,
    A_ON_GROUND,
    A_R0_DEV,
    A_RC_DEV,
    A_RM_DEV,
    A_RON_DEV,
    A_TH_MARK,
    A_TH_QMARK,
    A_TH_TIMER,
    A_THROTTLE,
    A_THRUST,
    A_VBUS,
    A_VBUS_MAX,
    A_VBUS_MIN,
    A_VBUS_MIN_RUN,
    A_VMOT,
    A_VRAIL,
    N_ENTROPIC,
    N_ROTORS,
    P_ARMED,
    P_BAT_C1,
    P_BAT_C2,
    P_BAT_CAP,
    P_BAT_CAP_MIN,
    P_BAT_CAP_TC,
    P_BAT_CUT_DELAY,
    P_BAT_DUDT,
    P_BAT_G_FORCED,
    P_BAT_G_STILL,
    P_BAT_HEAT_C,
    P_BAT_K,
    P_BAT_MODEL,
    P_BAT_NS,
    P_BAT_OPEN,
    P_BAT_R0,
    P_BAT_R0_TA,
    P_BAT_R1,
    P_BAT_R2,
    P_BAT_RC_TA,
    P_BAT_SOC0,
    P_BAT_T_REF,
    P_BAT_VIDEAL,
    P_BAT_VMAX,
    P_BAT_VMIN,
    P_BAT_WASH,
    P_CM,
    P_CONN_R,
    P_CONTACT,
    P_CONV_C,
    P_CONV_DUTY,
    P_CONV_ETA,
    P_CONV_FSW,
    P_CONV_L,
    P_CONV_MODEL,
    P_CONV_NSUB,
    P_CONV_RL,
    P_CONV_VSET,
    P_DISC_AREA,
    P_DRAG_LIN,
    P_DRAG_QUAD,
    P_ESC_CONST_I,
    P_ESC_COSS,
    P_ESC_DROP_T,
    P_ESC_DROP_V,
    P_ESC_ETA,
    P_ESC_FSW,
    P_ESC_G_FORCED,
    P_ESC_G_STILL,
    P_ESC_GAMMA,
    P_ESC_HEAT_C,
    P_ESC_LOSS,
    P_ESC_PQ,
    P_ESC_QG,
    P_ESC_RON,
    P_ESC_RON_TC,
    P_ESC_TDEAD,
    P_ESC_TSW,
    P_ESC_VGS,
    P_ESC_VMIN,
    P_ESC_VREF,
    P_ESC_VSD,
    P_ESC_WASH,
    P_EXT_FORCE,
    P_FCELL,
    P_FCELL_CAP_LOSS,
    P_FCELL_EMF_LOSS,
    P_FCELL_Q0,
    P_FCELL_R_EXCESS,
    P_FCELL_SOC0,
    P_GRAVITY,
    P_IDEAL_TMAX,
    P_INERTIA,
    P_LOAD_P,
    P_LOAD_R,
    P_MASS,
    P_MINV,
    P_MOT_ALPHA,
    P_MOT_CC,
    P_MOT_CW,
    P_MOT_FLUX_LOSS,
    P_MOT_G_FORCED,
    P_MOT_G_STILL,
    P_MOT_G_WC,
    P_MOT_KE_TC,
    P_MOT_T_REF,
    P_MOTOR_B,
    P_MOTOR_KE,
    P_MOTOR_L,
    P_MOTOR_MODEL,
    P_MOTOR_R,
    P_MOTOR_TC,
    P_RHO,
    P_T_AMB,
    P_THERMAL,
    P_WIND,
    R_J,
    R_KQ,
    R_KT1,
    R_KT2,
    R_POS,
    R_SPIN,
    X_CHARGE,
    X_CURRENT,
    X_DT_BAT,
    X_DT_CASE,
    X_DT_ESC,
    X_DT_WINDING,
    X_E_AERO,
    X_E_BLOSS,
    X_E_CHEM,
    X_E_CONV_IN,
    X_E_CONV_LOSS,
    X_E_COPPER,
    X_E_ENTROPIC,
    X_E_ESC_IN,
    X_E_ESC_LOSS,
    X_E_FRICTION,
    X_E_HEAT_AMB,
    X_E_LOADS,
    X_E_MOT_IN,
    X_E_SHAFT,
    X_E_TERM,
    X_IL,
    X_POS,
    X_QUAT,
    X_RC,
    X_ROTOR,
    X_VC,
    X_VEL,
)
from vehicle.rigid_body import dcm_elements
from vehicle.rotor import rotor_drag_torque, rotor_thrust

MOTOR_IDEAL = 0
MOTOR_DC = 1
MOTOR_DC_LOCKED = 2
CONVERTER_NONE = 0
CONVERTER_AVERAGED = 1
CONVERTER_SWITCHED = 2

# mechanical sub-state integrated by RK4: position, velocity, quaternion, body rates, rotor speeds
N_MECH = 17
# powers integrated alongside it: friction (4) and aerodynamic shaft work (4)
N_MECH_POWER = 2 * N_ROTORS
# work buffer of one physics step, by offset: motor torques (4) and thrust speeds (4), the
# windings' decay factors and what they were computed for (10), six per-motor quantities (6 x 4),
# RK4 start, stages and trial state (6 x 17), stage powers (4 x 8)
S_TORQUE = 0
S_THRUST_SPEED = 4
S_DECAY = 8
# per motor over the step: the ESC command, winding R, k_e, back-EMF; the substep-mean share of
# the start current (kept with the decay factors); the duty of the substep
S_COMMAND = 18
S_RM = S_COMMAND + N_ROTORS
S_KE = S_RM + N_ROTORS
S_EMF = S_KE + N_ROTORS
S_RL_MEAN = S_EMF + N_ROTORS
S_DUTY = S_RL_MEAN + N_ROTORS
S_Y0 = S_DUTY + N_ROTORS
S_K1 = S_Y0 + N_MECH
S_K2 = S_K1 + N_MECH
S_K3 = S_K2 + N_MECH
S_K4 = S_K3 + N_MECH
S_YT = S_K4 + N_MECH
S_P1 = S_YT + N_MECH
S_P2 = S_P1 + N_MECH_POWER
S_P3 = S_P2 + N_MECH_POWER
S_P4 = S_P3 + N_MECH_POWER
SCRATCH_SIZE = S_P4 + N_MECH_POWER
# [s] period of the thermal update: the fastest node (a motor winding, C/G ~ 6 s) is slower by far,
# and the heat is the exact increment of the loss accumulators whatever the period
THERMAL_PERIOD_S = 0.01


@njit
def _minv_row(
    p: np.ndarray, base: int, r0: float, r1: float, r2: float, r3: float, r4: float, r5: float
) -> float:
    """One row of the inverse 6x6 mass matrix (at ``p[base:base + 6]``) times the right-hand side."""
    return (
        p[base] * r0
        + p[base + 1] * r1
        + p[base + 2] * r2
        + p[base + 3] * r3
        + p[base + 4] * r4
        + p[base + 5] * r5
    )


@njit
def mechanical_derivative(
    s: np.ndarray,
    yo: int,
    p: np.ndarray,
    rot: np.ndarray,
    use_thrust_speed: bool,
    dyo: int,
    po: int,
) -> None:
    """Write d/dt of the mechanical state at ``s[yo:yo + N_MECH]`` into ``s[dyo:dyo + N_MECH]`` and
    the friction/aero powers [W] into ``s[po:po + N_MECH_POWER]``.

    ``s`` is the step's scratch buffer (see SCRATCH_SIZE): the electromagnetic torque on each rotor
    [N m], held over the step, at ``S_TORQUE``; at ``S_THRUST_SPEED`` the speed [rad/s] that
    replaces the rotor speed in the thrust law when ``use_thrust_speed`` (the paper library's
    locked-shaft motor, whose thrust follows a virtual speed). Offsets into one buffer, not views
    of it: a view is a reference-counted array made (and freed) each time, 4 calls a step.
    """
    if yo < 0 or dyo < 0 or po < 0:  # never: saying so lets LLVM drop numba's negative-index
        return  # wraparound (a compare and a select) from each of the ~40 accesses below
    qw, qx, qy, qz = s[yo + 6], s[yo + 7], s[yo + 8], s[yo + 9]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_elements(qw, qx, qy, qz)  # body -> NED
    wx, wy, wz = s[yo + 10], s[yo + 11], s[yo + 12]
    m = p[P_MASS]
    cx, cy, cz = p[P_CM], p[P_CM + 1], p[P_CM + 2]

    # gravity and the external (force-only payload) force, NED -> body
    g = p[P_GRAVITY]
    fnx = p[P_EXT_FORCE]
    fny = p[P_EXT_FORCE + 1]
    fnz = p[P_EXT_FORCE + 2] + m * g
    fbx_g = r00 * fnx + r10 * fny + r20 * fnz
    fby_g = r01 * fnx + r11 * fny + r21 * fnz
    fbz_g = r02 * fnx + r12 * fny + r22 * fnz
    fx = fbx_g
    fy = fby_g
    fz = fbz_g
    # gravity acts at the CM; the payload force (at the reference point) adds no moment
    mgx = r20 * m * g
    mgy = r21 * m * g
    mgz = r22 * m * g
    mx = cy * mgz - cz * mgy
    my = cz * mgx - cx * mgz
    mz = cx * mgy - cy * mgx

    # body drag from the air-relative velocity
    vax = s[yo + 3] - p[P_WIND]
    vay = s[yo + 4] - p[P_WIND + 1]
    vaz = s[yo + 5] - p[P_WIND + 2]
    vbx = r00 * vax + r10 * vay + r20 * vaz
    vby = r01 * vax + r11 * vay + r21 * vaz
    vbz = r02 * vax + r12 * vay + r22 * vaz
    fx -= p[P_DRAG_LIN] * vbx + p[P_DRAG_QUAD] * abs(vbx) * vbx
    fy -= p[P_DRAG_LIN + 1] * vby + p[P_DRAG_QUAD + 1] * abs(vby) * vby
    fz -= p[P_DRAG_LIN + 2] * vbz + p[P_DRAG_QUAD + 2] * abs(vbz) * vbz

    # rotors: thrust along -z_body at the hub, reaction torque on the airframe along the spin axis
    # n = (0, 0, -spin), gyroscopic torque -w x sum(J w_i n)
    h_rotor_z = 0.0
    b = p[P_MOTOR_B]
    tc = p[P_MOTOR_TC]
    for i in range(N_ROTORS):
        w_i = s[yo + 13 + i]
        if w_i < 0.0:
            w_i = 0.0
        spin = rot[i, R_SPIN]
        w_thrust = s[S_THRUST_SPEED + i] if use_thrust_speed else w_i
        thrust = rotor_thrust(w_thrust, rot[i, R_KT1], rot[i, R_KT2])
        q_aero = rotor_drag_torque(w_i, rot[i, R_KQ])
        tau_f = friction_torque(w_i, b, tc)
        px, py = rot[i, R_POS], rot[i, R_POS + 1]
        fz -= thrust
        # r x (0, 0, -T)
        mx += py * (-thrust)
        my -= px * (-thrust)
        tau_net = s[S_TORQUE + i] - tau_f
        mz += spin * tau_net
        h_rotor_z += -spin * rot[i, R_J] * w_i
        dw = (s[S_TORQUE + i] - tau_f - q_aero) / rot[i, R_J]
        if w_i <= 0.0 and dw < 0.0:
            dw = 0.0
        s[dyo + 13 + i] = dw
        s[po + i] = tau_f * w_i
        s[po + N_ROTORS + i] = q_aero * w_i
    # - w x (0, 0, h_z)
    mx -= wy * h_rotor_z
    my += wx * h_rotor_z

    # Newton-Euler about the reference point: [a; alpha] = Minv [F - m w x (w x c); M - w x I w]
    wcx = wy * cz - wz * cy
    wcy = wz * cx - wx * cz
    wcz = wx * cy - wy * cx
    ccx = wy * wcz - wz * wcy
    ccy = wz * wcx - wx * wcz
    ccz = wx * wcy - wy * wcx
    iwx = p[P_INERTIA] * wx + p[P_INERTIA + 1] * wy + p[P_INERTIA + 2] * wz
    iwy = p[P_INERTIA + 3] * wx + p[P_INERTIA + 4] * wy + p[P_INERTIA + 5] * wz
    iwz = p[P_INERTIA + 6] * wx + p[P_INERTIA + 7] * wy + p[P_INERTIA + 8] * wz
    rhs0 = fx - m * ccx
    rhs1 = fy - m * ccy
    rhs2 = fz - m * ccz
    rhs3 = mx - (wy * iwz - wz * iwy)
    rhs4 = my - (wz * iwx - wx * iwz)
    rhs5 = mz - (wx * iwy - wy * iwx)
    # the six rows of Minv one by one: no array allocated per call (this runs 4x per step)
    abx = _minv_row(p, P_MINV, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    aby = _minv_row(p, P_MINV + 6, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    abz = _minv_row(p, P_MINV + 12, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    alx = _minv_row(p, P_MINV + 18, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    aly = _minv_row(p, P_MINV + 24, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    alz = _minv_row(p, P_MINV + 30, rhs0, rhs1, rhs2, rhs3, rhs4, rhs5)
    s[dyo + 0] = s[yo + 3]
    s[dyo + 1] = s[yo + 4]
    s[dyo + 2] = s[yo + 5]
    s[dyo + 3] = r00 * abx + r01 * aby + r02 * abz
    s[dyo + 4] = r10 * abx + r11 * aby + r12 * abz
    s[dyo + 5] = r20 * abx + r21 * aby + r22 * abz
    s[dyo + 6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    s[dyo + 7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    s[dyo + 8] = 0.5 * (qw * wy + qz * wx - qx * wz)
    s[dyo + 9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    s[dyo + 10] = alx
    s[dyo + 11] = aly
    s[dyo + 12] = alz


@njit
def esc_bus_power(
    p: np.ndarray,
    aux: np.ndarray,
    k: int,
    output_power_w: float,
    bus_voltage_v: float,
    duty: float,
    current_a: float,
    current_mean_square_a2: float,
) -> float:
    """Power [W] ESC ``k`` draws from the bus to deliver ``output_power_w`` [W] to its motor.

    Fixed efficiency (loss model 0: the airframe's ``[esc] efficiency``), or the MOSFET bridge
    (powertrain/esc.py): the output plus conduction loss on the winding current's mean square
    [A^2] (PWM ripple included by the caller) with R_DS(on) at the ESC node's temperature,
    switching, gate, C_oss and dead-time losses at the mean current [A], and the quiescent draw
    while the bus is above the brown-out voltage.
    """
    if int(p[P_ESC_LOSS]) != ESC_LOSS_MOSFET:
        return esc_input_power(output_power_w, p[P_ESC_ETA])
    if bus_voltage_v < p[P_ESC_VMIN] or bus_voltage_v <= 0.0:
        return output_power_w
    r_on = p[P_ESC_RON] * (1.0 + aux[A_RON_DEV + k])
    loss = p[P_ESC_PQ]
    if duty > 0.0:
        loss += bridge_conduction_loss(current_mean_square_a2, duty, r_on)
        loss += bridge_switching_loss(
            bus_voltage_v,
            current_a,
            duty,
            p[P_ESC_TSW],
            p[P_ESC_QG],
            p[P_ESC_VGS],
            p[P_ESC_COSS],
            p[P_ESC_TDEAD],
            p[P_ESC_VSD],
            p[P_ESC_FSW],
        )
    return output_power_w + loss


@njit
def _implicit_bus(
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    v_bus: float,
    emf: float,
    r_series: float,
    p_conv: float,
    g_conv: float,
    i_src: float,
    dts: float,
    s: np.ndarray,
) -> float:
    """The bus voltage [V] with every ESC's input current linear in it, solved at once.

    Over the substep the winding current of motor k averages ``i = g (d V - e_k) / R + f i0``
    (the exact RL solution: ``f = tau / dt (1 - exp(-dt / tau))`` at ``S_RL_MEAN`` in the scratch
    ``s``, from the ``exp(-dt / tau)`` that ``rl_exact_step_decay`` uses; ``g = 1 - f``; the duty,
    R and back-EMF of each motor at ``S_DUTY``, ``S_RM`` and ``S_EMF``), so the ESC draws
    ``d i / eta``: a current ``a`` plus a conductance ``b`` on the bus, which ``bus_voltage`` solves
    exactly with the converter's load. With the speed controller (V_ref) the motor voltage is
    ``throttle V_ref`` whatever the bus: the ESC draws a constant power. The duty is the one at the
    previous bus voltage ``v_bus`` [V] (it only depends on it through V_ref and the brown-out
    threshold).
    """
    eta = p[P_ESC_ETA]
    a_cur = 0.0
    b_cond = 0.0
    p_cp = 0.0
    for k in range(N_ROTORS):
        d = s[S_DUTY + k]
        if d <= 0.0 or aux[A_ESC_DROP_T + k] > 0.0:
            continue
        r_mk = s[S_RM + k]
        f = s[S_RL_MEAN + k]
        g = 1.0 - f
        emf_m = s[S_EMF + k]
        i0 = x[X_CURRENT + k]
        if p[P_ESC_VREF] > 0.0:
            v_m = d * v_bus
            p_cp += esc_input_power(v_m * (g * (v_m - emf_m) / r_mk + f * i0), eta)
        else:
            a_k = d * (f * i0 - g * emf_m / r_mk)
            b_k = d * d * g / r_mk
            scale = 1.0 / eta if a_k + b_k * v_bus >= 0.0 else eta  # motoring, or regenerating
            a_cur += a_k * scale
            b_cond += b_k * scale
    return bus_voltage(emf, r_series, p_cp + p_conv, g_conv + b_cond, i_src + a_cur)


@njit
def _diode_clamp(aux: np.ndarray, s: np.ndarray, v_bus: float) -> bool:
    """Whether a driven motor's winding sees a negative drive ``d V - e`` at bus ``v_bus`` [V]
    (duty and back-EMF at ``S_DUTY`` and ``S_EMF`` in the scratch ``s``): its current then decays
    towards 0, where the diodes stop it."""
    for k in range(N_ROTORS):
        d = s[S_DUTY + k]
        if d <= 0.0 or aux[A_ESC_DROP_T + k] > 0.0:
            continue
        if d * v_bus - s[S_EMF + k] < 0.0:
            return True
    return False


@njit
def _electrical_step(
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    rot: np.ndarray,
    ocv_soc: np.ndarray,
    ocv_v: np.ndarray,
    t_s: float,
    dt: float,
    s: np.ndarray,
) -> None:
    """Advance bus, battery, ESCs, motor currents and converter over one physics step ``dt`` [s].

    Writes into the scratch ``s`` (see SCRATCH_SIZE) the step-average electromagnetic torque of
    each motor at ``S_TORQUE`` and, for the locked-shaft motor, its virtual thrust speed at
    ``S_THRUST_SPEED``. ``S_DECAY`` (10) holds each winding's ``exp(-dt / tau)`` over a substep,
    then the R, L and substep it was computed for: it is kept from step to step while they are the
    same (the same inputs, the same bits).
    """
    motor_model = int(p[P_MOTOR_MODEL])
    battery_model = int(p[P_BAT_MODEL])
    converter_model = int(p[P_CONV_MODEL])
    ns = p[P_BAT_NS]
    # temperature laws (powertrain/thermal.py) as the last thermal update left them in aux
    f_cap = 1.0 + aux[A_CAP_DEV]
    r_series = p[P_BAT_R0] * (1.0 + aux[A_R0_DEV]) if battery_model != BATTERY_IDEAL else 0.0
    # power-system failures (vehicle/power_failures.py): every term is 0 on a healthy vehicle
    failed_cell = p[P_FCELL] > 0.5
    r_cell_failed = 0.0
    if failed_cell:
        # one of the n_s series cells with (1 + excess) x its share of R0
        r_cell_failed = r_series / ns * (1.0 + p[P_FCELL_R_EXCESS])
        r_series = r_series * (ns - 1.0) / ns + r_cell_failed
    r_series += p[P_CONN_R]  # the pack's connector, between the pack and the bus
    implicit_bus = failed_cell or p[P_CONN_R] > 0.0
    ocv_cell_failed = 0.0
    r_b1 = p[P_BAT_R1] * (1.0 + aux[A_RC_DEV])
    r_b2 = p[P_BAT_R2] * (1.0 + aux[A_RC_DEV])
    r_m = p[P_MOTOR_R]
    l_m = p[P_MOTOR_L]
    ke = p[P_MOTOR_KE]
    eta_esc = p[P_ESC_ETA]
    v_ref = p[P_ESC_VREF]
    v_min_esc = p[P_ESC_VMIN]
    armed = p[P_ARMED]
    # the protection has opened, or an open cell has broken the string: the pack delivers nothing
    cut = aux[A_CUT] > 0.5 or p[P_BAT_OPEN] > 0.5
    # replica of the paper library: constant draw per speed controller, motors on an ideal source
    const_draw = p[P_ESC_CONST_I]
    mosfet_esc = int(p[P_ESC_LOSS]) == ESC_LOSS_MOSFET
    gamma = p[P_ESC_GAMMA]
    f_pwm = p[P_ESC_FSW]
    i_const_total = N_ROTORS * const_draw if const_draw > 0.0 else 0.0

    n_sub = 1
    if converter_model == CONVERTER_SWITCHED:
        n_sub = int(p[P_CONV_NSUB] * p[P_CONV_FSW] * dt + 0.5)
        if n_sub < 1:
            n_sub = 1
    dts = dt / n_sub
    # each winding's exp(-dts / tau) for the implicit bus and the RL step alike, recomputed only
    # when R (the thermal update's R(T)), L or the substep changed: exactly the value it would be
    # (and the implicit bus's share f of the start current in the substep-mean current)
    if motor_model != MOTOR_IDEAL:
        same_l_dt = s[S_DECAY + 8] == l_m and s[S_DECAY + 9] == dts
        for k in range(N_ROTORS):
            r_mk = r_m * (1.0 + aux[A_RM_DEV + k])
            if not (same_l_dt and s[S_DECAY + 4 + k] == r_mk):
                s[S_DECAY + k] = rl_decay(r_mk, l_m, dts)
                s[S_DECAY + 4 + k] = r_mk
                tau = l_m / r_mk
                s[S_RL_MEAN + k] = tau / dts * (1.0 - s[S_DECAY + k]) if tau > 0.0 else 0.0
        s[S_DECAY + 8] = l_m
        s[S_DECAY + 9] = dts
    # what holds for each motor over the whole step, computed once for the bus solve, the diode
    # check and the motor update alike: the command through the ESC's curve (the linear law
    # apart: numba's if-converted throttle_law called pow even for gamma = 1, 12 calls a step),
    # the winding's R at its temperature, k_e at the magnets' and the back-EMF at the start speed
    if throttle_law_is_linear(gamma):
        for k in range(N_ROTORS):
            s[S_COMMAND + k] = aux[A_THROTTLE + k]
    else:
        for k in range(N_ROTORS):
            s[S_COMMAND + k] = throttle_law(aux[A_THROTTLE + k], gamma)
    for k in range(N_ROTORS):
        s[S_RM + k] = r_m * (1.0 + aux[A_RM_DEV + k])
        ke_k = ke * (1.0 + aux[A_KE_DEV + k]) * (1.0 - p[P_MOT_FLUX_LOSS + k])
        s[S_KE + k] = ke_k
        s[S_EMF + k] = ke_k * x[X_ROTOR + k] if motor_model == MOTOR_DC else 0.0

    v_bus = aux[A_VBUS]
    v_min_step = 1e30
    v_max_step = -1e30
    i_bat_mean = 0.0
    ocv_mean = 0.0
    for k in range(N_ROTORS):
        s[S_TORQUE + k] = 0.0
        s[S_THRUST_SPEED + k] = 0.0
        aux[A_VMOT + k] = 0.0
        aux[A_IESC + k] = 0.0
        aux[A_IMOT + k] = 0.0
        aux[A_DUTY + k] = 0.0

    for sub in range(n_sub):
        soc = usable_soc(state_of_charge(p[P_BAT_SOC0], x[X_CHARGE], p[P_BAT_CAP]), f_cap)
        ocv = open_circuit_voltage(
            battery_model, soc, ns, p[P_BAT_VIDEAL], p[P_BAT_VMAX], p[P_BAT_K], ocv_soc, ocv_v
        )
        if failed_cell:
            # the failed cell at its own state of charge: (1 - loss) of a cell's capacity since it failed
            q_cell = p[P_BAT_CAP] * (1.0 - p[P_FCELL_CAP_LOSS])
            soc_f = p[P_FCELL_SOC0] - (x[X_CHARGE] - p[P_FCELL_Q0]) / q_cell if q_cell > 0.0 else 0.0
            soc_f = usable_soc(0.0 if soc_f < 0.0 else (1.0 if soc_f > 1.0 else soc_f), f_cap)
            ocv_cell_failed = (1.0 - p[P_FCELL_EMF_LOSS]) * open_circuit_voltage(
                battery_model, soc_f, 1.0, p[P_BAT_VIDEAL], p[P_BAT_VMAX], p[P_BAT_K], ocv_soc, ocv_v
            )
            ocv = ocv * (ns - 1.0) / ns + ocv_cell_failed
        if cut:
            ocv = 0.0
        emf = ocv - x[X_RC] - x[X_RC + 1]
        if cut:
            emf = 0.0

        # converter seen from the bus
        p_conv = 0.0
        g_conv = 0.0
        i_src = 0.0
        switch_on = False
        if converter_model == CONVERTER_AVERAGED:
            p_conv, g_conv = averaged_input_load(
                p[P_CONV_DUTY], p[P_CONV_VSET], p[P_CONV_ETA], p[P_LOAD_P], p[P_LOAD_R]
            )
        elif converter_model == CONVERTER_SWITCHED:
            # sample the PWM at the substep midpoint: substep starts fall on the period
            # boundaries, where rounding would flip the switch at random (duty jitter)
            t_sub = t_s + (sub + 0.5) * dts
            phase = t_sub * p[P_CONV_FSW]
            phase = phase - math.floor(phase)
            d_conv = converter_duty(v_bus, p[P_CONV_DUTY], p[P_CONV_VSET])
            switch_on = phase < d_conv
            if switch_on:
                i_src = x[X_IL]

        # the ESC draw depends on the bus voltage (duty, power balance): the bus is solved
        # implicitly, with each ESC's input current linear in the bus voltage (_implicit_bus). Two
        # fixed-point passes on the start-of-substep currents would need 4 R_bat d^2 / R_motor << 1,
        # which fails even on a new pack spinning up at full throttle (0.6), and more so on an aged
        # (soh 0.05: R0 ~0.1 ohm) or cold pack or behind a failed connector: they fell onto the
        # bus's maximum-power point E / 2. They stay for the loads that are not linear in the bus:
        # the paper's constant draw, the ideal motor, the MOSFET ESC's losses (unless a failure
        # adds series resistance: then the implicit bus, without those losses' bus dependence)
        p_esc_total = 0.0
        implicit = (
            const_draw <= 0.0 and motor_model != MOTOR_IDEAL and (implicit_bus or not mosfet_esc)
        )
        v_duty = v_bus  # the bus voltage the ESCs set their duty at (implicit: the one of the solve)
        if implicit:
            for k in range(N_ROTORS):
                s[S_DUTY + k] = esc_duty(s[S_COMMAND + k], v_duty, v_ref, armed, v_min_esc)
            v_bus = _implicit_bus(x, aux, p, v_bus, emf, r_series, p_conv, g_conv, i_src, dts, s)
            if not implicit_bus and _diode_clamp(aux, s, v_bus):
                # a winding whose current would reverse runs into the bridge's diodes: the current
                # stops at 0 and is no longer linear in the bus; the healthy vehicle keeps the
                # fixed point there (a throttle step down: the pack barely loaded)
                implicit = False
                v_bus = v_duty
        for _it in range(0 if implicit else 2):
            p_esc_total = 0.0
            for k in range(N_ROTORS):
                d = esc_duty(s[S_COMMAND + k], v_bus, v_ref, armed, v_min_esc)
                i_k = 0.0
                if aux[A_ESC_DROP_T + k] > 0.0:
                    d = 0.0  # the ESC is rebooting after a brown-out of its supply
                if motor_model == MOTOR_IDEAL:
                    tau = ideal_motor_torque(d, p[P_IDEAL_TMAX]) * (1.0 - p[P_MOT_FLUX_LOSS + k])
                    p_out = tau * x[X_ROTOR + k]
                else:
                    i_k = x[X_CURRENT + k]
                    p_out = d * v_bus * i_k
                if mosfet_esc:
                    p_esc_total += esc_bus_power(p, aux, k, p_out, v_bus, d, i_k, i_k * i_k)
                else:
                    p_esc_total += esc_input_power(p_out, eta_esc)
            if const_draw > 0.0:
                p_esc_total = 0.0
            v_bus = bus_voltage(emf, r_series, p_esc_total + p_conv, g_conv, i_src + i_const_total)

        # motors over the substep with the duty at this bus voltage
        p_esc_total = 0.0
        if not implicit:
            v_duty = v_bus
            for k in range(N_ROTORS):
                s[S_DUTY + k] = esc_duty(s[S_COMMAND + k], v_duty, v_ref, armed, v_min_esc)
        for k in range(N_ROTORS):
            d = s[S_DUTY + k]
            if aux[A_ESC_DROP_T + k] > 0.0:
                d = 0.0
            v_m = d * v_bus
            w = x[X_ROTOR + k]
            if motor_model == MOTOR_IDEAL:
                tau = ideal_motor_torque(d, p[P_IDEAL_TMAX]) * (1.0 - p[P_MOT_FLUX_LOSS + k])
                p_out = tau * w
                i_mean = 0.0
                i_sq = 0.0
                x[X_E_SHAFT + k] += p_out * dts
                s[S_TORQUE + k] += tau * dts / dt
            else:
                # the magnets at the case temperature, and a demagnetised motor's flux loss (k_t = k_e)
                ke_k = s[S_KE + k]
                emf_m = s[S_EMF + k]
                i0 = x[X_CURRENT + k]
                r_mk = s[S_RM + k]  # the copper winding at its temperature
                if d <= 0.0:
                    # bridge off: the winding is open once the current has decayed through the diodes
                    i1, i_mean, i_sq = rl_exact_step_decay(i0, -emf_m, r_mk, l_m, dts, s[S_DECAY + k])
                    p_out = 0.0
                    v_m = 0.0
                else:
                    i1, i_mean, i_sq = rl_exact_step_decay(i0, v_m - emf_m, r_mk, l_m, dts, s[S_DECAY + k])
                    p_out = v_m * i_mean
                if mosfet_esc:
                    # the PWM ripple the averaged current hides: dI^2 / 12 more mean square, heating
                    # the winding (and the MOSFETs), drawn from the bus with the motor's power
                    ripple_ms = triangle_ripple_mean_square(pwm_ripple_peak_to_peak(v_bus, d, l_m, f_pwm))
                    i_sq += ripple_ms * dts
                    p_out += r_mk * ripple_ms
                x[X_CURRENT + k] = i1
                x[X_E_COPPER + k] += r_mk * i_sq
                x[X_E_SHAFT + k] += emf_m * i_mean * dts
                s[S_TORQUE + k] += ke_k * i_mean * dts / dt
                if motor_model == MOTOR_DC_LOCKED:
                    s[S_THRUST_SPEED + k] += v_m / ke_k * dts / dt
            if mosfet_esc:
                p_in = esc_bus_power(p, aux, k, p_out, v_bus, d, i_mean, i_sq / dts)
            else:
                p_in = esc_input_power(p_out, eta_esc)
            if const_draw > 0.0:
                p_in = const_draw * v_bus
            p_esc_total += p_in
            x[X_E_ESC_IN + k] += p_in * dts
            x[X_E_ESC_LOSS + k] += (p_in - p_out) * dts
            x[X_E_MOT_IN + k] += p_out * dts
            aux[A_VMOT + k] += v_m * dts / dt
            aux[A_IMOT + k] += i_mean * dts / dt
            aux[A_DUTY + k] += d * dts / dt
            if v_bus > 0.0:
                aux[A_IESC + k] += p_in / v_bus * dts / dt

        # the bus at the substep-average ESC power: the battery current follows from it
        if implicit:
            pass  # the implicit bus carries these currents (the quadratic's root may be the other one)
        elif const_draw > 0.0:
            v_bus = bus_voltage(emf, r_series, p_conv, g_conv, i_src + i_const_total)
            p_esc_total = i_const_total * v_bus
        else:
            v_bus = bus_voltage(emf, r_series, p_esc_total + p_conv, g_conv, i_src)
        i_conv = 0.0
        if v_bus > 0.0:
            i_conv = p_conv / v_bus + g_conv * v_bus + i_src
        i_esc = p_esc_total / v_bus if v_bus > 0.0 else 0.0
        i_bat = i_esc + i_conv
        if cut:
            i_bat = 0.0

        # converter internals
        if converter_model == CONVERTER_AVERAGED:
            p_in_conv = p_conv + g_conv * v_bus * v_bus
            x[X_E_CONV_IN] += p_in_conv * dts
            x[X_E_LOADS] += p[P_CONV_ETA] * p_in_conv * dts
            x[X_E_CONV_LOSS] += (1.0 - p[P_CONV_ETA]) * p_in_conv * dts
            d_conv = converter_duty(v_bus, p[P_CONV_DUTY], p[P_CONV_VSET])
            aux[A_VRAIL] = d_conv * v_bus
        elif converter_model == CONVERTER_SWITCHED:
            i_load = rail_load_current(x[X_VC], p[P_LOAD_P], p[P_LOAD_R], p[P_CONV_VSET])
            i_l0 = x[X_IL]
            e_stored0 = 0.5 * p[P_CONV_L] * i_l0 * i_l0 + 0.5 * p[P_CONV_C] * x[X_VC] * x[X_VC]
            i_l1, v_c1 = switched_substep(
                i_l0,
                x[X_VC],
                switch_on,
                v_bus,
                p[P_CONV_L],
                p[P_CONV_C],
                p[P_CONV_RL],
                i_load,
                dts,
            )
            p_in_conv = v_bus * i_src
            p_load = x[X_VC] * i_load
            x[X_IL] = i_l1
            x[X_VC] = v_c1
            e_stored1 = 0.5 * p[P_CONV_L] * i_l1 * i_l1 + 0.5 * p[P_CONV_C] * v_c1 * v_c1
            x[X_E_CONV_IN] += p_in_conv * dts
            x[X_E_LOADS] += p_load * dts
            # what is neither load nor stored is lost (inductor resistance, the diode's clamp)
            x[X_E_CONV_LOSS] += p_in_conv * dts - p_load * dts - (e_stored1 - e_stored0)
            aux[A_VRAIL] = v_c1

        # battery
        x[X_CHARGE] += i_bat * dts
        x[X_E_CHEM] += ocv * i_bat * dts
        x[X_E_TERM] += v_bus * i_bat * dts
        loss = r_series * i_bat * i_bat
        if battery_model != BATTERY_IDEAL:
            if r_b1 > 0.0:
                loss += x[X_RC] * x[X_RC] / r_b1
                x[X_RC] += rc_branch_derivative(i_bat, x[X_RC], r_b1, p[P_BAT_C1]) * dts
            if r_b2 > 0.0:
                loss += x[X_RC + 1] * x[X_RC + 1] / r_b2
                x[X_RC + 1] += rc_branch_derivative(i_bat, x[X_RC + 1], r_b2, p[P_BAT_C2]) * dts
        x[X_E_BLOSS] += loss * dts

        i_bat_mean += i_bat * dts / dt
        ocv_mean += ocv * dts / dt
        if v_bus < v_min_step:
            v_min_step = v_bus
        if v_bus > v_max_step:
            v_max_step = v_bus

    aux[A_VBUS] = v_bus
    aux[A_VBUS_MIN] = v_min_step
    aux[A_VBUS_MAX] = v_max_step
    aux[A_IBAT] = i_bat_mean
    aux[A_OCV] = ocv_mean
    if converter_model == CONVERTER_NONE:
        aux[A_VRAIL] = 0.0
    if failed_cell:
        # its terminal voltage: its EMF less its share of the RC branches and its own R0 drop
        # (a shorted cell has no polarisation of its own: the lumped RC branches stay the others')
        v_rc = (1.0 - p[P_FCELL_EMF_LOSS]) * (x[X_RC] + x[X_RC + 1]) / ns
        v_cell = ocv_cell_failed - v_rc - r_cell_failed * i_bat_mean
        aux[A_FCELL_V] = 0.0 if cut else v_cell

    # ESC brown-out: a failing ESC whose supply sags below its threshold drops out and reboots
    for k in range(N_ROTORS):
        v_drop = p[P_ESC_DROP_V + k]
        if v_drop > 0.0 and armed > 0.5 and v_min_step < v_drop:
            if aux[A_ESC_DROP_T + k] <= 0.0:
                aux[A_ESC_DROP_N + k] += 1.0
            aux[A_ESC_DROP_T + k] = p[P_ESC_DROP_T]  # held in reset while the supply stays low
        elif aux[A_ESC_DROP_T + k] > 0.0:
            aux[A_ESC_DROP_T + k] -= dt

    # pack protection: terminal cell voltage below the minimum for longer than the delay (at the
    # pack's terminals: a connector's drop, between them and the bus, is not the pack's)
    if battery_model != BATTERY_IDEAL and not cut:
        soc = usable_soc(state_of_charge(p[P_BAT_SOC0], x[X_CHARGE], p[P_BAT_CAP]), f_cap)
        v_pack_min = v_min_step + p[P_CONN_R] * i_bat_mean
        if v_pack_min / ns < p[P_BAT_VMIN] or soc <= 0.0:
            aux[A_LOW_T] += dt
        else:
            aux[A_LOW_T] = 0.0
        # the timer only runs while the voltage is low (a zero delay must not trip a healthy pack)
        if (aux[A_LOW_T] > 0.0 and aux[A_LOW_T] >= p[P_BAT_CUT_DELAY]) or soc <= 0.0:
            aux[A_CUT] = 1.0
    if armed > 0.5 and v_bus < v_min_esc:
        aux[A_BROWNOUT] += 1.0
    if v_min_step < aux[A_VBUS_MIN_RUN]:
        aux[A_VBUS_MIN_RUN] = v_min_step


@njit
def physics_step(
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    rot: np.ndarray,
    ocv_soc: np.ndarray,
    ocv_v: np.ndarray,
    t_s: float,
    dt: float,
    scratch: np.ndarray,
) -> None:
    """Advance the coupled system by one physics step ``dt`` [s] starting at time ``t_s`` [s]."""
    # every buffer is a stretch of ``scratch`` (see SCRATCH_SIZE), addressed by its offset:
    # nothing is allocated per step, and no view of it is made either (each is a counted reference)
    s = scratch
    _electrical_step(x, aux, p, rot, ocv_soc, ocv_v, t_s, dt, s)
    use_thrust_speed = int(p[P_MOTOR_MODEL]) == MOTOR_DC_LOCKED

    # RK4 on the mechanical sub-state, with friction and aero power integrated alongside; the
    # stages in a loop, so the one call site compiles one mechanical_derivative (offsets written
    # as module constants at four call sites were typed as literals: four copies to compile)
    y0, k1, k2, k3, k4, yt = S_Y0, S_K1, S_K2, S_K3, S_K4, S_YT
    p1, p2, p3, p4 = S_P1, S_P2, S_P3, S_P4
    for j in range(N_MECH):
        s[y0 + j] = x[j]
        s[yt + j] = x[j]
    for stage in range(4):
        if stage > 0:
            h = dt if stage == 3 else 0.5 * dt  # the trial state of stages 2, 3 (dt / 2) and 4 (dt)
            k_prev = k1 + (stage - 1) * N_MECH
            for j in range(N_MECH):
                s[yt + j] = s[y0 + j] + h * s[k_prev + j]
        mechanical_derivative(s, yt, p, rot, use_thrust_speed, k1 + stage * N_MECH, p1 + stage * N_MECH_POWER)
    for j in range(N_MECH):
        x[j] = s[y0 + j] + dt / 6.0 * (s[k1 + j] + 2.0 * s[k2 + j] + 2.0 * s[k3 + j] + s[k4 + j])
    for k in range(N_ROTORS):
        x[X_E_FRICTION + k] += dt / 6.0 * (s[p1 + k] + 2.0 * s[p2 + k] + 2.0 * s[p3 + k] + s[p4 + k])
        f = N_ROTORS + k
        x[X_E_AERO + k] += dt / 6.0 * (s[p1 + f] + 2.0 * s[p2 + f] + 2.0 * s[p3 + f] + s[p4 + f])
        if x[X_ROTOR + k] < 0.0:
            x[X_ROTOR + k] = 0.0

    # keep the attitude a unit quaternion (squares as products: numba compiles ``q ** 2`` to a
    # call of libm's pow, which was a fifth of the step; both are the correctly rounded square)
    qw, qx, qy, qz = x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3]
    qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    for j in range(4):
        x[X_QUAT + j] /= qn

    # (airborne and already marked so, the contact has nothing to do: skip the call and its view)
    if p[P_CONTACT] > 0.5 and not (x[X_POS + 2] < 0.0 and aux[A_ON_GROUND] == 0.0):
        resolve_ground_contact(x, aux, s[y0 : y0 + N_MECH], dt)

    for j in range(3):
        aux[A_ACC + j] = (x[X_VEL + j] - s[y0 + X_VEL + j]) / dt
    for k in range(N_ROTORS):
        w_t = s[S_THRUST_SPEED + k] if use_thrust_speed else x[X_ROTOR + k]
        aux[A_THRUST + k] = rotor_thrust(w_t, rot[k, R_KT1], rot[k, R_KT2])
    if -x[X_POS + 2] > aux[A_ALT_MAX]:
        aux[A_ALT_MAX] = -x[X_POS + 2]
    if p[P_THERMAL] > 0.5:
        aux[A_TH_TIMER] += dt
        if aux[A_TH_TIMER] >= THERMAL_PERIOD_S - 0.5 * dt:
            thermal_step(x, aux, p, aux[A_TH_TIMER])
            aux[A_TH_TIMER] = 0.0


@njit
def thermal_step(x: np.ndarray, aux: np.ndarray, p: np.ndarray, dt: float) -> None:
    """Advance the thermal nodes over ``dt`` [s] (explicit Euler: every node's time constant is
    seconds or more) with the heat of the losses since the last update: the increments of the loss
    accumulators since their marks in aux [J]. Battery: the R0 and RC losses; motor winding: copper;
    motor case: bearing, windage and iron (the friction torque's work); ESC: its conversion loss.
    The pack also takes the cells' reversible heat ``-dQ T dU/dT`` of the charge passed since the
    last update (counted in ``energy_battery_entropic``: heat in = losses + entropic). The heat
    convected to the air is counted in ``energy_heat_to_ambient``, so the bookkeeping closes
    exactly. Then the temperature laws at the new temperatures go into aux for the electrical
    step: pack resistances and capacity, winding resistance, MOSFET R_DS(on), and the magnets'
    flux (k_e = k_t) at the motor case temperature.
    """
    heat0 = aux[A_TH_MARK : A_TH_MARK + 1 + 3 * N_ROTORS]
    vax = x[X_VEL] - p[P_WIND]
    vay = x[X_VEL + 1] - p[P_WIND + 1]
    vaz = x[X_VEL + 2] - p[P_WIND + 2]
    v_air_sq = vax * vax + vay * vay + vaz * vaz
    wash_mean = 0.0
    to_air = 0.0
    rise_motor_max = -1e30
    for k in range(N_ROTORS):
        v_i = rotor_wash_speed(aux[A_THRUST + k], p[P_RHO], p[P_DISC_AREA])
        wash_mean += v_i / N_ROTORS
        # motor k: winding and case, the case in its own rotor's wash
        g_case = convective_conductance(p[P_MOT_G_STILL], p[P_MOT_G_FORCED], math.sqrt(v_air_sq + v_i * v_i))
        dtw = x[X_DT_WINDING + k]
        dtc = x[X_DT_CASE + k]
        q_wc = p[P_MOT_G_WC] * (dtw - dtc) * dt
        q_air = g_case * dtc * dt
        x[X_DT_WINDING + k] = dtw + ((x[X_E_COPPER + k] - heat0[1 + k]) - q_wc) / p[P_MOT_CW]
        q_friction = x[X_E_FRICTION + k] - heat0[1 + N_ROTORS + k]
        x[X_DT_CASE + k] = dtc + (q_friction + q_wc - q_air) / p[P_MOT_CC]
        to_air += q_air
        # ESC k on the arm, in a share of the wash
        v_e = p[P_ESC_WASH] * v_i
        g_esc = convective_conductance(p[P_ESC_G_STILL], p[P_ESC_G_FORCED], math.sqrt(v_air_sq + v_e * v_e))
        q_air = g_esc * x[X_DT_ESC + k] * dt
        x[X_DT_ESC + k] += ((x[X_E_ESC_LOSS + k] - heat0[1 + 2 * N_ROTORS + k]) - q_air) / p[P_ESC_HEAT_C]
        to_air += q_air
        if x[X_DT_WINDING + k] > MAX_TEMPERATURE_RISE_K:
            x[X_DT_WINDING + k] = MAX_TEMPERATURE_RISE_K
        if x[X_DT_WINDING + k] > rise_motor_max:
            rise_motor_max = x[X_DT_WINDING + k]
    v_b = p[P_BAT_WASH] * wash_mean
    g_bat = convective_conductance(p[P_BAT_G_STILL], p[P_BAT_G_FORCED], math.sqrt(v_air_sq + v_b * v_b))
    q_bat = x[X_E_BLOSS] - heat0[0]
    entropic = False
    for j in range(N_ENTROPIC):
        if p[P_BAT_DUDT + j] != 0.0:
            entropic = True
    if entropic:
        # the reversible heat of the charge passed since the last update, at the pack's temperature
        soc = state_of_charge(p[P_BAT_SOC0], x[X_CHARGE], p[P_BAT_CAP])
        du_dt = p[P_BAT_NS] * uniform_table(p, P_BAT_DUDT, N_ENTROPIC, soc)
        q_rev = entropic_heat(x[X_CHARGE] - aux[A_TH_QMARK], p[P_T_AMB] + x[X_DT_BAT], du_dt)
        x[X_E_ENTROPIC] += q_rev
        q_bat += q_rev
    aux[A_TH_QMARK] = x[X_CHARGE]
    q_air = g_bat * x[X_DT_BAT] * dt
    x[X_DT_BAT] += (q_bat - q_air) / p[P_BAT_HEAT_C]
    if x[X_DT_BAT] > MAX_TEMPERATURE_RISE_K:
        x[X_DT_BAT] = MAX_TEMPERATURE_RISE_K
    to_air += q_air
    x[X_E_HEAT_AMB] += to_air
    if dt > 0.0:
        aux[A_BAT_HEAT] = q_bat / dt
    heat0[0] = x[X_E_BLOSS]
    for k in range(N_ROTORS):
        heat0[1 + k] = x[X_E_COPPER + k]
        heat0[1 + N_ROTORS + k] = x[X_E_FRICTION + k]
        heat0[1 + 2 * N_ROTORS + k] = x[X_E_ESC_LOSS + k]
        rise_over_reference = x[X_DT_WINDING + k] - (p[P_MOT_T_REF] - p[P_T_AMB])
        aux[A_RM_DEV + k] = copper_resistance_factor(rise_over_reference, p[P_MOT_ALPHA]) - 1.0
        if p[P_MOT_KE_TC] != 0.0:
            rise_case = x[X_DT_CASE + k] - (p[P_MOT_T_REF] - p[P_T_AMB])
            aux[A_KE_DEV + k] = magnet_flux_factor(rise_case, p[P_MOT_KE_TC]) - 1.0
        if p[P_ESC_RON_TC] != 0.0:
            t_esc = p[P_T_AMB] + x[X_DT_ESC + k]
            aux[A_RON_DEV + k] = mosfet_resistance_factor(t_esc, p[P_ESC_RON_TC]) - 1.0
    model = int(p[P_BAT_MODEL])
    if model == BATTERY_SHEPHERD or model == BATTERY_THEVENIN:
        t_bat = p[P_T_AMB] + x[X_DT_BAT]
        aux[A_R0_DEV] = arrhenius_factor(t_bat, p[P_BAT_T_REF], p[P_BAT_R0_TA]) - 1.0
        aux[A_RC_DEV] = arrhenius_factor(t_bat, p[P_BAT_T_REF], p[P_BAT_RC_TA]) - 1.0
        aux[A_CAP_DEV] = capacity_fraction(t_bat, p[P_BAT_T_REF], p[P_BAT_CAP_TC], p[P_BAT_CAP_MIN]) - 1.0
    if x[X_DT_BAT] > aux[A_DT_BAT_MAX]:
        aux[A_DT_BAT_MAX] = x[X_DT_BAT]
    if rise_motor_max > aux[A_DT_MOT_MAX]:
        aux[A_DT_MOT_MAX] = rise_motor_max


@njit
def step_many(
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    rot: np.ndarray,
    ocv_soc: np.ndarray,
    ocv_v: np.ndarray,
    t_us: int,
    dt_us: int,
    n: int,
) -> int:
    """Advance ``n`` physics steps of ``dt_us`` [µs] from integer time ``t_us``; returns the end time [µs]."""
    scratch = np.zeros(SCRATCH_SIZE)
    dt = dt_us * 1e-6
    t = t_us
    for _ in range(n):
        physics_step(x, aux, p, rot, ocv_soc, ocv_v, t * 1e-6, dt, scratch)
        t += dt_us
    return t


@njit
def step_batch(
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    rot: np.ndarray,
    ocv_soc: np.ndarray,
    ocv_v: np.ndarray,
    t_us: int,
    dt_us: int,
    n: int,
) -> int:
    """Advance ``m`` vehicles ``n`` physics steps each in one compiled call; returns the end time [µs].

    Row ``i`` of ``x`` (m, STATE_SIZE), ``aux`` (m, AUX_SIZE), ``p`` (m, PARAM_SIZE), ``rot``
    (m, 4, ROTOR_SIZE), ``ocv_soc`` and ``ocv_v`` (m, table length) is one vehicle, stepped exactly
    as :func:`step_many` steps it (same arithmetic, same result bit for bit). Vehicle by vehicle:
    each one's arrays stay in cache for its ``n`` steps.
    """
    scratch = np.zeros(SCRATCH_SIZE)
    dt = dt_us * 1e-6
    for i in range(x.shape[0]):
        xi, ai, pi, ri, si, vi = x[i], aux[i], p[i], rot[i], ocv_soc[i], ocv_v[i]
        t = t_us
        for _ in range(n):
            physics_step(xi, ai, pi, ri, si, vi, t * 1e-6, dt, scratch)
            t += dt_us
    return t_us + n * dt_us
