"""The cascaded controllers, compiled: position -> velocity (50 Hz), attitude -> rate -> mixer (250 Hz).

Every function here is written once over floats and numpy arrays and compiled with
:func:`common.jit.njit` (plain Python with ``SITL_NO_JIT=1``). Gains and limits come in a
flat ``g`` array filled from the :class:`~sitl.autopilot.params.ParameterStore` (indices ``G_*``);
controller memory lives in flat state arrays (indices ``S_*`` / ``P_*``) that the Python side can
read: the P, I and D terms of every PID are stored after each step (``S_RATE_TERMS``,
``P_VEL_TERMS``).

Discrete PID (:func:`pid_step`): explicit ``dt``; derivative on the measurement (no kick on setpoint
steps) through a first-order low-pass; output limit; anti-windup by conditional integration (the
integrator does not move further into a saturation, whether the saturation is the PID's own output
limit or reported by the mixer) plus an integrator clamp.

Mixer (:func:`mix`): ``u = M [tau_x, tau_y, tau_z, T]`` with ``M`` the pseudo-inverse of the rotor
effectiveness (rows in units of the max thrust of one motor). Saturation priorities, PX4-style
without air-mode: roll/pitch first (their spread is scaled to fit 0..1 only when it cannot fit
otherwise), then the collective is reduced to bring the top motor to 1 (attitude wins over climb),
a small boost (``MIX_BOOST``) lifts the bottom motor to 0 before roll/pitch are reduced, and yaw gets
whatever room is left.
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import njit
from common.layout import Layout

# --- gain / limit array g ---------------------------------------------------------------------------
GAINS = Layout(
    (
        ("roll_p", 1, "1/s"),
        ("pitch_p", 1, "1/s"),
        ("yaw_p", 1, "1/s"),  # already divided by the yaw weight
        ("yaw_w", 1, "-"),  # PX4 MC_YAW_WEIGHT
        ("rate_max", 3, "rad/s"),  # roll, pitch, yaw
        ("rate_p", 3, "1/s"),
        ("rate_i", 3, "1/s^2"),
        ("rate_d", 3, "-"),
        ("rate_ilim", 3, "rad/s^2"),
        ("inertia", 3, "kg m^2"),
        ("tmax", 1, "N"),  # max thrust per motor
        ("thr_mdl", 1, "-"),  # THR_MDL_FAC
        ("dterm_alpha", 1, "-"),  # low-pass coefficient of the rate D term per control step
        ("idle", 1, "-"),
        ("xy_p", 1, "1/s"),
        ("z_p", 1, "1/s"),
        ("xy_vel_p", 1, "1/s"),
        ("xy_vel_i", 1, "1/s^2"),
        ("xy_vel_d", 1, "-"),
        ("z_vel_p", 1, "1/s"),
        ("z_vel_i", 1, "1/s^2"),
        ("z_vel_d", 1, "-"),
        ("vel_xy_max", 1, "m/s"),  # speed limit of the current mode
        ("vel_up_max", 1, "m/s"),
        ("vel_dn_max", 1, "m/s"),
        ("tilt_max", 1, "rad"),
        ("thr_hover", 1, "-"),
        ("thr_min", 1, "-"),
        ("thr_max", 1, "-"),
        ("gravity", 1, "m/s^2"),
        ("vscale", 1, "-"),  # battery scaling factor applied to motor commands (1 = none)
    )
)
G_ROLL_P = GAINS["roll_p"]
G_PITCH_P = GAINS["pitch_p"]
G_YAW_P = GAINS["yaw_p"]
G_YAW_W = GAINS["yaw_w"]
G_RATE_MAX = GAINS["rate_max"]
G_RATE_P = GAINS["rate_p"]
G_RATE_I = GAINS["rate_i"]
G_RATE_D = GAINS["rate_d"]
G_RATE_ILIM = GAINS["rate_ilim"]
G_INERTIA = GAINS["inertia"]
G_TMAX = GAINS["tmax"]
G_THR_MDL = GAINS["thr_mdl"]
G_DTERM_ALPHA = GAINS["dterm_alpha"]
G_IDLE = GAINS["idle"]
G_XY_P = GAINS["xy_p"]
G_Z_P = GAINS["z_p"]
G_XY_VEL_P = GAINS["xy_vel_p"]
G_XY_VEL_I = GAINS["xy_vel_i"]
G_XY_VEL_D = GAINS["xy_vel_d"]
G_Z_VEL_P = GAINS["z_vel_p"]
G_Z_VEL_I = GAINS["z_vel_i"]
G_Z_VEL_D = GAINS["z_vel_d"]
G_VEL_XY_MAX = GAINS["vel_xy_max"]
G_VEL_UP_MAX = GAINS["vel_up_max"]
G_VEL_DN_MAX = GAINS["vel_dn_max"]
G_TILT_MAX = GAINS["tilt_max"]
G_THR_HOVER = GAINS["thr_hover"]
G_THR_MIN = GAINS["thr_min"]
G_THR_MAX = GAINS["thr_max"]
G_GRAVITY = GAINS["gravity"]
G_VSCALE = GAINS["vscale"]
G_SIZE = GAINS.size

# --- inner-loop state array -------------------------------------------------------------------------
RATE_STATE = Layout(
    (
        ("rate_int", 3, "rad/s^2"),  # integrators
        ("rate_prev", 3, "rad/s"),  # previous measured rate
        ("rate_dfilt", 3, "rad/s^2"),  # filtered derivative of the measurement
        ("rate_terms", 9, "rad/s^2"),  # (P, I, D) x (roll, pitch, yaw)
        ("sat_pos", 3, "-"),  # mixer saturation flags per axis (positive direction)
        ("sat_neg", 3, "-"),
        ("rate_sp", 3, "rad/s"),  # last rate setpoint
        ("torque", 3, "N m"),  # last torque setpoint
        ("thrust_used", 1, "-"),  # collective actually delivered after desaturation
        ("init", 1, "bool"),
    )
)
S_RATE_INT = RATE_STATE["rate_int"]
S_RATE_PREV = RATE_STATE["rate_prev"]
S_RATE_DFILT = RATE_STATE["rate_dfilt"]
S_RATE_TERMS = RATE_STATE["rate_terms"]
S_SAT_POS = RATE_STATE["sat_pos"]
S_SAT_NEG = RATE_STATE["sat_neg"]
S_RATE_SP = RATE_STATE["rate_sp"]
S_TORQUE = RATE_STATE["torque"]
S_THRUST_USED = RATE_STATE["thrust_used"]
S_INIT = RATE_STATE["init"]
S_SIZE = RATE_STATE.size

# --- outer-loop state array -------------------------------------------------------------------------
POSITION_STATE = Layout(
    (
        ("vel_int", 3, "m/s^2"),  # integrators
        ("vel_prev", 3, "m/s"),  # previous measured velocity
        ("vel_dfilt", 3, "m/s^2"),  # filtered acceleration estimate
        ("vel_terms", 9, "m/s^2"),  # (P, I, D) x (N, E, D)
        ("vel_sp", 3, "m/s"),  # last velocity setpoint
        ("acc_sp", 3, "m/s^2"),  # last acceleration setpoint
        ("init", 1, "bool"),
    )
)
P_VEL_INT = POSITION_STATE["vel_int"]
P_VEL_PREV = POSITION_STATE["vel_prev"]
P_VEL_DFILT = POSITION_STATE["vel_dfilt"]
P_VEL_TERMS = POSITION_STATE["vel_terms"]
P_VEL_SP = POSITION_STATE["vel_sp"]
P_ACC_SP = POSITION_STATE["acc_sp"]
P_INIT = POSITION_STATE["init"]
P_SIZE = POSITION_STATE.size

MIX_BOOST = 0.1  # [-] largest collective increase to keep the lowest motor above 0


@njit
def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@njit
def pid_step(
    st: np.ndarray,
    i_int: int,
    err: float,
    p_gain: float,
    i_gain: float,
    d_term: float,
    dt: float,
    out_lim: float,
    i_lim: float,
    sat_pos: bool,
    sat_neg: bool,
) -> float:
    """One discrete PID step; ``st[i_int]`` is the integrator, ``d_term`` the precomputed D output.

    Returns ``clamp(P + I + D, -out_lim, out_lim)``; the integrator only moves when that does not
    push further into a saturation (own limit or ``sat_pos``/``sat_neg`` from downstream).
    """
    p = p_gain * err
    i = st[i_int]
    u = p + i + d_term
    up = sat_pos or u > out_lim
    down = sat_neg or u < -out_lim
    di = i_gain * err * dt
    if not ((di > 0.0 and up) or (di < 0.0 and down)):
        i = clamp(i + di, -i_lim, i_lim)
        st[i_int] = i
    return clamp(p + i + d_term, -out_lim, out_lim)


@njit
def thrust_model_inverse(u: float, k: float) -> float:
    """Motor command for a normalized thrust ``u`` under PX4's ``thrust = (1 - k) c + k c^2``."""
    if u <= 0.0:
        return 0.0
    if k <= 1e-6:
        return u
    a = 1.0 - k
    return (-a + math.sqrt(a * a + 4.0 * k * u)) / (2.0 * k)


# --- quaternion helpers (w, x, y, z), Hamilton, body -> NED --------------------------------------
@njit
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@njit
def _dcm_z(q0, q1, q2, q3):
    """Third column of the rotation body -> NED (the body z axis in NED)."""
    return 2.0 * (q1 * q3 + q0 * q2), 2.0 * (q2 * q3 - q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit
def attitude_control(q: np.ndarray, q_sp: np.ndarray, yaw_rate_ff: float, g: np.ndarray, rate_sp: np.ndarray):
    """PX4's quaternion attitude controller: tilt first, yaw with weight ``G_YAW_W`` -> rate setpoint."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    d0, d1, d2, d3 = q_sp[0], q_sp[1], q_sp[2], q_sp[3]
    ex, ey, ez = _dcm_z(q0, q1, q2, q3)
    fx, fy, fz = _dcm_z(d0, d1, d2, d3)
    # shortest rotation taking e_z to e_z_d (world frame)
    cx, cy, cz = ey * fz - ez * fy, ez * fx - ex * fz, ex * fy - ey * fx
    w = 1.0 + ex * fx + ey * fy + ez * fz
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    if n < 1e-9 or abs(cx / n) > 1.0 - 1e-5 or abs(cy / n) > 1.0 - 1e-5:
        r0, r1, r2, r3 = d0, d1, d2, d3
    else:
        r0, r1, r2, r3 = _qmul(w / n, cx / n, cy / n, cz / n, q0, q1, q2, q3)
    # yaw part that is left: q_mix = qd_red^-1 * qd, scaled by the yaw weight
    m0, m1, m2, m3 = _qmul(r0, -r1, -r2, -r3, d0, d1, d2, d3)
    if m0 < 0.0:
        m0, m1, m2, m3 = -m0, -m1, -m2, -m3
    m0 = clamp(m0, -1.0, 1.0)
    m3 = clamp(m3, -1.0, 1.0)
    yw = g[G_YAW_W]
    d0, d1, d2, d3 = _qmul(
        r0, r1, r2, r3, math.cos(yw * math.acos(m0)), 0.0, 0.0, math.sin(yw * math.asin(m3))
    )
    e0, e1, e2, e3 = _qmul(q0, -q1, -q2, -q3, d0, d1, d2, d3)
    if e0 < 0.0:
        e1, e2, e3 = -e1, -e2, -e3
    rate_sp[0] = 2.0 * e1 * g[G_ROLL_P]
    rate_sp[1] = 2.0 * e2 * g[G_PITCH_P]
    rate_sp[2] = 2.0 * e3 * g[G_YAW_P]
    if yaw_rate_ff == yaw_rate_ff:  # not NaN: world yaw rate expressed in the body frame
        zx, zy, zz = _dcm_z(q0, -q1, -q2, -q3)
        rate_sp[0] += zx * yaw_rate_ff
        rate_sp[1] += zy * yaw_rate_ff
        rate_sp[2] += zz * yaw_rate_ff
    for k in range(3):
        rate_sp[k] = clamp(rate_sp[k], -g[G_RATE_MAX + k], g[G_RATE_MAX + k])


@njit
def rate_control(
    rates: np.ndarray, rate_sp: np.ndarray, g: np.ndarray, st: np.ndarray, dt: float, torque: np.ndarray
):
    """Rate PID per axis -> angular acceleration -> torque [N m] through the inertia estimate."""
    alpha = g[G_DTERM_ALPHA]
    init = st[S_INIT] > 0.5
    for k in range(3):
        meas = rates[k]
        dmeas = (meas - st[S_RATE_PREV + k]) / dt if init else 0.0
        st[S_RATE_PREV + k] = meas
        df = st[S_RATE_DFILT + k] + alpha * (dmeas - st[S_RATE_DFILT + k])
        st[S_RATE_DFILT + k] = df
        d = -g[G_RATE_D + k] * df
        err = rate_sp[k] - meas
        acc_lim = 1e4
        a = pid_step(
            st,
            S_RATE_INT + k,
            err,
            g[G_RATE_P + k],
            g[G_RATE_I + k],
            d,
            dt,
            acc_lim,
            g[G_RATE_ILIM + k],
            st[S_SAT_POS + k] > 0.5,
            st[S_SAT_NEG + k] > 0.5,
        )
        st[S_RATE_TERMS + 3 * k] = g[G_RATE_P + k] * err
        st[S_RATE_TERMS + 3 * k + 1] = st[S_RATE_INT + k]
        st[S_RATE_TERMS + 3 * k + 2] = d
        torque[k] = a * g[G_INERTIA + k]
    st[S_INIT] = 1.0


@njit
def mix(
    torque: np.ndarray, thrust: float, alloc: np.ndarray, g: np.ndarray, st: np.ndarray, out: np.ndarray
) -> None:
    """Allocate torque [N m] and collective thrust [0..1] to motor commands ``out`` (0..1).

    Records the saturation flags per axis in ``st`` for the rate integrators' anti-windup.
    """
    n = alloc.shape[0]
    tmax = g[G_TMAX]
    tx, ty, tz = torque[0] / tmax, torque[1] / tmax, torque[2] / tmax
    total = thrust * n
    # roll/pitch, yaw and collective shares per motor: one allocation
    ayt = np.empty(3 * n)
    a = ayt[:n]
    y = ayt[n : 2 * n]
    t = ayt[2 * n :]
    for i in range(n):
        a[i] = alloc[i, 0] * tx + alloc[i, 1] * ty
        y[i] = alloc[i, 2] * tz
        t[i] = alloc[i, 3] * total
    for k in range(3):
        st[S_SAT_POS + k] = 0.0
        st[S_SAT_NEG + k] = 0.0
    rp_sat = False
    # = a.max(), a.min() (a NaN wins, as numpy's), as a loop: numba's array max/min are generic
    # implementations that cost more to compile than the whole loop
    amax = amin = a[0]
    nan = math.isnan(amax)
    for i in range(1, n):
        v = a[i]
        if not nan:
            if math.isnan(v):
                amax = amin = v
                nan = True
            else:
                if v > amax:
                    amax = v
                if v < amin:
                    amin = v
    spread = amax - amin
    if spread > 1.0:
        for i in range(n):
            a[i] /= spread
        rp_sat = True
    # collective: bring the top motor down to 1 (attitude wins over climb)
    umax = -1e9
    umin = 1e9
    for i in range(n):
        u = t[i] + a[i]
        umax = max(umax, u)
        umin = min(umin, u)
    shift = 0.0
    if umax > 1.0:
        shift = 1.0 - umax
    elif umin < 0.0:
        shift = min(-umin, MIX_BOOST)
    umin += shift
    if umin < 0.0:
        # not enough room at the bottom: reduce roll/pitch until the lowest motor is at 0
        f = 1.0
        for i in range(n):
            u = t[i] + shift + a[i]
            if u < 0.0 and a[i] < 0.0:
                f = min(f, (t[i] + shift) / -a[i])
        f = max(f, 0.0)
        for i in range(n):
            a[i] *= f
        rp_sat = True
    for i in range(n):
        out[i] = clamp(t[i] + shift + a[i], 0.0, 1.0)
    # yaw gets the room that is left
    fy = 1.0
    for i in range(n):
        if y[i] > 0.0:
            fy = min(fy, (1.0 - out[i]) / y[i])
        elif y[i] < 0.0:
            fy = min(fy, out[i] / -y[i])
    fy = max(fy, 0.0)
    for i in range(n):
        out[i] = clamp(out[i] + fy * y[i], 0.0, 1.0)
    if rp_sat:
        for k in range(2):
            if torque[k] > 0.0:
                st[S_SAT_POS + k] = 1.0
            elif torque[k] < 0.0:
                st[S_SAT_NEG + k] = 1.0
    if fy < 1.0:
        if torque[2] > 0.0:
            st[S_SAT_POS + 2] = 1.0
        elif torque[2] < 0.0:
            st[S_SAT_NEG + 2] = 1.0
    st[S_THRUST_USED] = thrust + shift / max(alloc[0, 3] * n, 1e-9)
    # normalized thrust -> motor command (thrust model, battery scaling)
    k_mdl = g[G_THR_MDL]
    vs = g[G_VSCALE]
    for i in range(n):
        out[i] = clamp(thrust_model_inverse(out[i], k_mdl) * vs, 0.0, 1.0)


@njit
def inner_loop(
    q: np.ndarray,
    rates: np.ndarray,
    q_sp: np.ndarray,
    yaw_rate_ff: float,
    thrust: float,
    rate_sp_in: np.ndarray,
    use_rate_sp: bool,
    g: np.ndarray,
    st: np.ndarray,
    alloc: np.ndarray,
    dt: float,
    out: np.ndarray,
) -> None:
    """One 250 Hz step: attitude (unless ``use_rate_sp``) -> rate -> mixer -> ``out`` motor commands."""
    # the rate and torque set-points are computed in their slots of ``st`` (views: nothing allocated
    # per step; no callee writes another slot they read)
    rate_sp = st[S_RATE_SP : S_RATE_SP + 3]
    if use_rate_sp:
        for k in range(3):
            rate_sp[k] = rate_sp_in[k]
    else:
        attitude_control(q, q_sp, yaw_rate_ff, g, rate_sp)
    torque = st[S_TORQUE : S_TORQUE + 3]
    rate_control(rates, rate_sp, g, st, dt, torque)
    mix(torque, thrust, alloc, g, st, out)


@njit
def control_step(
    fly: bool,
    idle: float,
    q: np.ndarray,
    rates: np.ndarray,
    q_sp: np.ndarray,
    yaw_rate_ff: float,
    thrust: float,
    rate_sp_in: np.ndarray,
    g: np.ndarray,
    st: np.ndarray,
    alloc: np.ndarray,
    dt: float,
    out: np.ndarray,
) -> None:
    """The 250 Hz part of ``Autopilot.update``: :func:`inner_loop` when flying, else ``idle`` per motor."""
    if fly:
        inner_loop(q, rates, q_sp, yaw_rate_ff, thrust, rate_sp_in, False, g, st, alloc, dt, out)
    else:
        for i in range(out.shape[0]):
            out[i] = idle


@njit
def thrust_to_attitude(tx: float, ty: float, tz: float, yaw: float, q_out: np.ndarray) -> float:
    """PX4 bodyzToAttitude: attitude whose -z_body is the thrust vector (NED), heading ``yaw``.

    Returns the thrust magnitude.
    """
    mag = math.sqrt(tx * tx + ty * ty + tz * tz)
    if mag > 1e-9:
        bz0, bz1, bz2 = -tx / mag, -ty / mag, -tz / mag
    else:
        bz0, bz1, bz2 = 0.0, 0.0, 1.0
    yc0, yc1 = -math.sin(yaw), math.cos(yaw)
    # body_x = y_C x body_z
    bx0, bx1, bx2 = yc1 * bz2, -yc0 * bz2, yc0 * bz1 - yc1 * bz0
    if bz2 < 0.0:
        bx0, bx1, bx2 = -bx0, -bx1, -bx2
    nx = math.sqrt(bx0 * bx0 + bx1 * bx1 + bx2 * bx2)
    if nx < 1e-9:
        bx0, bx1, bx2 = 0.0, 0.0, 1.0
    else:
        bx0, bx1, bx2 = bx0 / nx, bx1 / nx, bx2 / nx
    by0, by1, by2 = bz1 * bx2 - bz2 * bx1, bz2 * bx0 - bz0 * bx2, bz0 * bx1 - bz1 * bx0
    # rotation matrix columns (bx, by, bz) -> quaternion
    r00, r01, r02 = bx0, by0, bz0
    r10, r11, r12 = bx1, by1, bz1
    r20, r21, r22 = bx2, by2, bz2
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2.0
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2.0
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = math.sqrt(1.0 + r22 - r00 - r11) * 2.0
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    q_out[0], q_out[1], q_out[2], q_out[3] = w, x, y, z
    return mag


@njit
def position_control(
    pos: np.ndarray,
    vel: np.ndarray,
    pos_sp: np.ndarray,
    vel_ff: np.ndarray,
    yaw_sp: float,
    g: np.ndarray,
    st: np.ndarray,
    dt: float,
    q_sp: np.ndarray,
) -> float:
    """PX4 PositionControl: position P -> velocity PID -> acceleration -> thrust vector -> attitude.

    An axis whose ``pos_sp`` is NaN is velocity-controlled from ``vel_ff`` (NaN = 0). Writes the
    attitude setpoint into ``q_sp`` and returns the collective thrust (normalized 0..1).
    """
    # the velocity and acceleration set-points are computed in their slots of ``st`` (views: nothing
    # allocated per step); the previous step's acceleration is read before its slot is written
    vsp = st[P_VEL_SP : P_VEL_SP + 3]
    for k in range(3):
        ff = vel_ff[k] if vel_ff[k] == vel_ff[k] else 0.0
        if pos_sp[k] == pos_sp[k]:
            kp = g[G_XY_P] if k < 2 else g[G_Z_P]
            vsp[k] = ff + kp * (pos_sp[k] - pos[k])
        else:
            vsp[k] = ff
    vxy = math.sqrt(vsp[0] * vsp[0] + vsp[1] * vsp[1])
    vmax = g[G_VEL_XY_MAX]
    if vxy > vmax:
        vsp[0] *= vmax / vxy
        vsp[1] *= vmax / vxy
    vsp[2] = clamp(vsp[2], -g[G_VEL_UP_MAX], g[G_VEL_DN_MAX])
    init = st[P_INIT] > 0.5
    grav = g[G_GRAVITY]
    hover = g[G_THR_HOVER]
    thr_min, thr_max = g[G_THR_MIN], g[G_THR_MAX]
    # saturation of the previous step's thrust for the integrators
    acc = st[P_ACC_SP : P_ACC_SP + 3]
    for k in range(3):
        dmeas = (vel[k] - st[P_VEL_PREV + k]) / dt if init else 0.0
        st[P_VEL_PREV + k] = vel[k]
        df = st[P_VEL_DFILT + k] + 0.5 * (dmeas - st[P_VEL_DFILT + k])
        st[P_VEL_DFILT + k] = df
        if k < 2:
            kp, ki, kd = g[G_XY_VEL_P], g[G_XY_VEL_I], g[G_XY_VEL_D]
            ilim = grav * math.tan(g[G_TILT_MAX])
        else:
            kp, ki, kd = g[G_Z_VEL_P], g[G_Z_VEL_I], g[G_Z_VEL_D]
            ilim = grav
        d = -kd * df
        err = vsp[k] - vel[k]
        sat_pos = False
        sat_neg = False
        if k == 2:
            # thrust at its limits: acc_z > 0 (down) means less thrust
            prev_acc_z = st[P_ACC_SP + 2]
            thr_prev = hover - prev_acc_z * hover / grav
            sat_pos = thr_prev <= thr_min
            sat_neg = thr_prev >= thr_max
        acc[k] = pid_step(st, P_VEL_INT + k, err, kp, ki, d, dt, 3.0 * grav, ilim, sat_pos, sat_neg)
        st[P_VEL_TERMS + 3 * k] = kp * err
        st[P_VEL_TERMS + 3 * k + 1] = st[P_VEL_INT + k]
        st[P_VEL_TERMS + 3 * k + 2] = d
    st[P_INIT] = 1.0
    # acceleration -> thrust vector (PX4 _accelerationControl) with the tilt limit
    bz0, bz1, bz2 = -acc[0], -acc[1], grav
    n = math.sqrt(bz0 * bz0 + bz1 * bz1 + bz2 * bz2)
    bz0, bz1, bz2 = bz0 / n, bz1 / n, bz2 / n
    tilt = math.acos(clamp(bz2, -1.0, 1.0))
    tmax = g[G_TILT_MAX]
    if tilt > tmax:
        h = math.sqrt(bz0 * bz0 + bz1 * bz1)
        bz0, bz1, bz2 = bz0 / h * math.sin(tmax), bz1 / h * math.sin(tmax), math.cos(tmax)
    collective = acc[2] * (hover / grav) - hover
    collective /= bz2
    collective = min(collective, -thr_min)
    # the maximum thrust leaves the vertical component first
    if -collective > thr_max:
        collective = -thr_max
    return thrust_to_attitude(bz0 * collective, bz1 * collective, bz2 * collective, yaw_sp, q_sp)
