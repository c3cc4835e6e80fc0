"""A 15-state error-state EKF on the IMU, baro, magnetometer and GPS (in the spirit of PX4's EKF2).

Nominal state: attitude quaternion q (w,x,y,z, body FRD -> NED), NED velocity [m/s], NED position
[m] about the origin, gyro bias [rad/s] and accelerometer bias [m/s^2] (FRD). Error state (15):
body-frame attitude error dθ (q_true = q ⊗ [1, dθ/2]), dv, dp, dbg, dba; its covariance P.

- Prediction at every IMU reading (HIL_SENSOR with the accel+gyro bits of ``fields_updated``):
  strapdown on the bias-corrected readings, covariance through the linearised error dynamics.
- Fusion, one scalar at a time (no matrix inverse), each behind an innovation gate: the test
  ratio innov² / (gate² · S) must be <= 1, else the measurement is rejected and counted
  (PX4 EKF2_*_GATE). Magnetometer (3 axes against the earth field, body frame), baro height
  (relative to the first reading), GPS N/E position and N/E/D velocity. Before the GPS origin is
  set, a fake N/E position of 0 (PX4's "fake position" while not aiding) bounds the drift.
- Initial alignment (PX4 EKF2 ``initialiseTilt`` and the mag heading reset): tilt from the mean
  accelerometer, heading from the mean magnetometer against the earth field, over the first
  ``ALIGN_SAMPLES`` IMU readings (0.1 s). Its covariance: EKF2_ANGERR_INIT, then those means fused
  as measurements (gravity with the accelerometer bias, the earth field) at their white noise over
  the samples, so a static vehicle is aligned to about 1 deg of tilt and 3 deg of heading at once.
- Health: test ratios, rejection counts, a stuck-gyro detector (bit-identical readings of a noisy
  sensor), vibration metrics (high-pass accelerometer and gyro RMS as PX4's VIBRATION reports).

Everything is one flat float64 array (``EKF_LAYOUT``) so the compiled control ticks of
``sitl.embedded`` can run it; the Python side is ``sitl.autopilot.estimator.EkfEstimator``.
Noises, gates and timeouts are PX4 EKF2 parameters (``TUNING``: EKF2_GYR_NOISE, EKF2_ACC_NOISE,
EKF2_GYR_B_NOISE, EKF2_ACC_B_NOISE, EKF2_BARO_NOISE, EKF2_MAG_NOISE, EKF2_GPS_P_NOISE,
EKF2_GPS_V_NOISE, EKF2_MAG_GATE, EKF2_BARO_GATE, EKF2_GPS_P_GATE, EKF2_GPS_V_GATE, EKF2_ANGERR_INIT,
EKF2_NOAID_TOUT) with PX4's defaults, held in the array (``E_NOISE``): the autopilot's parameter
store writes them there (set over MAVLink or in the scenario's ``[params]``).
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import njit
from common.layout import Layout
from common.rotation import dcm_elements

N_ERR = 15  # error-state size
ALIGN_SAMPLES = 25  # IMU readings averaged for the initial alignment (0.1 s at 250 Hz)
GRAVITY = 9.80665  # [m/s^2]
STUCK_SAMPLES = 50  # identical gyro readings in a row that mean a stuck sensor (0.2 s at 250 Hz)

# error-state offsets
DTH, DV, DP, DBG, DBA = 0, 3, 6, 9, 12

# the tuning table (E_NOISE + NZ_*): PX4 EKF2 parameters, with PX4's defaults; the autopilot's
# parameter store (sitl/autopilot/params.py: ranges) writes it (EkfEstimator.apply_params)
(
    NZ_GYRO,
    NZ_ACCEL,
    NZ_GYRO_BIAS,
    NZ_ACCEL_BIAS,
    NZ_BARO,
    NZ_MAG,
    NZ_GPS_POS,
    NZ_GPS_VEL,
    NZ_GATE_MAG,
    NZ_GATE_BARO,
    NZ_GATE_POS,
    NZ_GATE_VEL,
    NZ_ANGERR_INIT,
    NZ_NOAID_TOUT,
) = range(14)
TUNING = (
    ("EKF2_GYR_NOISE", 0.015),  # [rad/s]
    ("EKF2_ACC_NOISE", 0.35),  # [m/s^2]
    ("EKF2_GYR_B_NOISE", 0.001),  # [rad/s^2]
    ("EKF2_ACC_B_NOISE", 0.003),  # [m/s^3]
    ("EKF2_BARO_NOISE", 3.5),  # [m]
    ("EKF2_MAG_NOISE", 0.05),  # [gauss]
    ("EKF2_GPS_P_NOISE", 0.5),  # [m] (floor of the reported eph)
    ("EKF2_GPS_V_NOISE", 0.3),  # [m/s]
    ("EKF2_MAG_GATE", 3.0),  # [SD]
    ("EKF2_BARO_GATE", 5.0),  # [SD]
    ("EKF2_GPS_P_GATE", 5.0),  # [SD]
    ("EKF2_GPS_V_GATE", 5.0),  # [SD]
    ("EKF2_ANGERR_INIT", 0.1),  # [rad] attitude uncertainty before the averaged readings are fused
    ("EKF2_NOAID_TOUT", 5_000_000),  # [us] dead reckoning without GPS this long, then fake position
)
TUNING_PARAMS = tuple(name for name, _v in TUNING)
DEFAULT_NOISE = tuple(float(v) for _n, v in TUNING)

# innovation channels (test ratio, rejection and fusion counts)
CH_MAG, CH_BARO, CH_POS, CH_VEL = 0, 1, 2, 3
N_CH = 4

EKF_LAYOUT = Layout(
    (
        ("q", 4, "-"),
        ("vel", 3, "m/s"),
        ("pos", 3, "m"),
        ("gyro_bias", 3, "rad/s"),
        ("accel_bias", 3, "m/s^2"),
        ("cov", N_ERR * N_ERR, "mixed"),
        ("rates", 3, "rad/s"),  # bias-corrected gyro of the last IMU reading (control input)
        ("accel", 3, "m/s^2"),  # bias-corrected specific force of the last IMU reading
        ("last_t", 1, "us"),
        ("aligned", 1, "-"),
        ("n_align", 1, "-"),
        ("align_accel", 3, "m/s^2"),
        ("align_mag", 3, "gauss"),
        ("mag_earth", 3, "gauss"),  # NED earth field (0: take it from the alignment)
        ("mag_earth_known", 1, "-"),
        ("baro_ref", 1, "m"),
        ("baro_ref_set", 1, "-"),
        ("origin_set", 1, "-"),
        ("last_pos_fuse_t", 1, "us"),  # last accepted GPS position
        ("last_vel_fuse_t", 1, "us"),
        ("test_ratio", N_CH, "-"),  # last (largest component's) test ratio per channel
        ("rejected", N_CH, "-"),
        ("fused", N_CH, "-"),
        ("mag_last", 3, "gauss"),  # the last magnetometer reading (pre-arm strength check)
        ("gyro_prev", 3, "rad/s"),
        ("gyro_same", 1, "-"),
        ("gyro_stuck", 1, "-"),
        ("accel_lp", 3, "m/s^2"),  # low-pass of the accelerometer (vibration metric)
        ("vibe", 3, "m/s^2"),  # RMS of accel minus its low-pass, each axis (VIBRATION)
        ("gyro_vibe", 1, "rad/s"),
        ("gyro_lp", 3, "rad/s"),
        ("noise", len(DEFAULT_NOISE), "mixed"),
        ("fake_pos", 2, "m"),  # N/E held while there is no horizontal aiding (PX4 fake position)
        ("fake_active", 1, "-"),
        ("baro_rej_since", 1, "us"),  # first of the baro rejections in a row (-1: none)
    )
)
E_Q = EKF_LAYOUT["q"]
E_VEL = EKF_LAYOUT["vel"]
E_POS = EKF_LAYOUT["pos"]
E_BG = EKF_LAYOUT["gyro_bias"]
E_BA = EKF_LAYOUT["accel_bias"]
E_P = EKF_LAYOUT["cov"]
E_RATES = EKF_LAYOUT["rates"]
E_ACCEL = EKF_LAYOUT["accel"]
E_LAST_T = EKF_LAYOUT["last_t"]
E_ALIGNED = EKF_LAYOUT["aligned"]
E_N_ALIGN = EKF_LAYOUT["n_align"]
E_ALIGN_ACC = EKF_LAYOUT["align_accel"]
E_ALIGN_MAG = EKF_LAYOUT["align_mag"]
E_MAG_EARTH = EKF_LAYOUT["mag_earth"]
E_MAG_EARTH_KNOWN = EKF_LAYOUT["mag_earth_known"]
E_BARO_REF = EKF_LAYOUT["baro_ref"]
E_BARO_REF_SET = EKF_LAYOUT["baro_ref_set"]
E_ORIGIN_SET = EKF_LAYOUT["origin_set"]
E_LAST_POS_T = EKF_LAYOUT["last_pos_fuse_t"]
E_LAST_VEL_T = EKF_LAYOUT["last_vel_fuse_t"]
E_TEST = EKF_LAYOUT["test_ratio"]
E_REJ = EKF_LAYOUT["rejected"]
E_FUSED = EKF_LAYOUT["fused"]
E_MAG_LAST = EKF_LAYOUT["mag_last"]
E_GYRO_PREV = EKF_LAYOUT["gyro_prev"]
E_GYRO_SAME = EKF_LAYOUT["gyro_same"]
E_GYRO_STUCK = EKF_LAYOUT["gyro_stuck"]
E_ACC_LP = EKF_LAYOUT["accel_lp"]
E_VIBE = EKF_LAYOUT["vibe"]
E_GYRO_VIBE = EKF_LAYOUT["gyro_vibe"]
E_GYRO_LP = EKF_LAYOUT["gyro_lp"]
E_NOISE = EKF_LAYOUT["noise"]
E_FAKE_POS = EKF_LAYOUT["fake_pos"]
E_FAKE_ACTIVE = EKF_LAYOUT["fake_active"]
E_BARO_REJ_SINCE = EKF_LAYOUT["baro_rej_since"]
E_SIZE = EKF_LAYOUT.size

# HIL_SENSOR array record (what the filter reads of HIL_SENSOR), built by sitl.messages callers
HS_LAYOUT = Layout(
    (
        ("time_usec", 1, "us"),
        ("accel", 3, "m/s^2, FRD"),
        ("gyro", 3, "rad/s, FRD"),
        ("mag", 3, "gauss, FRD"),
        ("pressure_alt", 1, "m"),
        ("fields_updated", 1, "HIL_SENSOR_UPDATED_FLAGS"),
    )
)
HS_TIME = HS_LAYOUT["time_usec"]
HS_ACCEL = HS_LAYOUT["accel"]
HS_GYRO = HS_LAYOUT["gyro"]
HS_MAG = HS_LAYOUT["mag"]
HS_PRESSURE_ALT = HS_LAYOUT["pressure_alt"]
HS_FIELDS = HS_LAYOUT["fields_updated"]
HS_SIZE = HS_LAYOUT.size

HIL_ACCEL_GYRO = 0x3F  # HIL_SENSOR_UPDATED_FLAGS XACC..ZGYRO
HIL_MAG = 0x1C0
HIL_BARO = 0x1A00

# initial standard deviations of the error state
_INIT_SIGMA_ATT = 0.3  # [rad] before the alignment
_INIT_SIGMA_VEL = 0.5  # [m/s]
_INIT_SIGMA_POS = 0.5  # [m]
_INIT_SIGMA_BG = 0.01  # [rad/s]
_INIT_SIGMA_BA = 0.2  # [m/s^2]
_FAKE_POS_SIGMA = 0.5  # [m] fake position while not aiding (PX4)
_VIBE_TAU_S = 0.1  # [s] low-pass of the vibration metrics
HGT_RESET_US = 5_000_000  # baro rejected this long in a row: the height is reset to it (PX4 timeout)


def new_state() -> np.ndarray:
    """A fresh filter array (not aligned; default noise)."""
    e = np.zeros(E_SIZE)
    e[E_Q] = 1.0
    e[E_NOISE : E_NOISE + len(DEFAULT_NOISE)] = DEFAULT_NOISE
    e[E_LAST_T] = -1.0
    e[E_BARO_REJ_SINCE] = -1.0
    reset_covariance(e)
    return e


@njit
def reset_covariance(e: np.ndarray) -> None:
    """The initial diagonal covariance."""
    for i in range(N_ERR * N_ERR):
        e[E_P + i] = 0.0
    for i in range(3):
        _pset(e, DTH + i, DTH + i, _INIT_SIGMA_ATT**2)
        _pset(e, DV + i, DV + i, _INIT_SIGMA_VEL**2)
        _pset(e, DP + i, DP + i, _INIT_SIGMA_POS**2)
        _pset(e, DBG + i, DBG + i, _INIT_SIGMA_BG**2)
        _pset(e, DBA + i, DBA + i, _INIT_SIGMA_BA**2)


@njit
def _pget(e: np.ndarray, i: int, j: int) -> float:
    return e[E_P + i * N_ERR + j]


@njit
def _pset(e: np.ndarray, i: int, j: int, v: float) -> None:
    e[E_P + i * N_ERR + j] = v


@njit
def _rot(e: np.ndarray, r: np.ndarray) -> None:
    """Rotation matrix body -> NED of the filter's quaternion into ``r`` (3x3)."""
    w, x, y, z = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@njit
def _rotate_q(e: np.ndarray, ax: float, ay: float, az: float) -> None:
    """q <- q ⊗ exp([ax, ay, az]) (a body-frame rotation vector [rad]), normalised."""
    ang = math.sqrt(ax * ax + ay * ay + az * az)
    if ang > 1e-12:
        s = math.sin(0.5 * ang) / ang
        dw, dx, dy, dz = math.cos(0.5 * ang), ax * s, ay * s, az * s
    else:
        dw, dx, dy, dz = 1.0, 0.5 * ax, 0.5 * ay, 0.5 * az
    w, x, y, z = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
    nw = w * dw - x * dx - y * dy - z * dz
    nx = w * dx + x * dw + y * dz - z * dy
    ny = w * dy - x * dz + y * dw + z * dx
    nz = w * dz + x * dy - y * dx + z * dw
    n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    if nw < 0.0:
        n = -n
    e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3] = nw / n, nx / n, ny / n, nz / n


@njit
def _align(e: np.ndarray) -> None:
    """Attitude from the averaged accelerometer (tilt) and magnetometer (heading)."""
    n = e[E_N_ALIGN]
    fx, fy, fz = e[E_ALIGN_ACC] / n, e[E_ALIGN_ACC + 1] / n, e[E_ALIGN_ACC + 2] / n
    mx, my, mz = e[E_ALIGN_MAG] / n, e[E_ALIGN_MAG + 1] / n, e[E_ALIGN_MAG + 2] / n
    # at rest the specific force is -g in body axes: roll and pitch from its direction
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.sqrt(fy * fy + fz * fz))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # magnetometer levelled (body -> a frame with yaw 0)
    hx = mx * cp + my * sr * sp + mz * cr * sp
    hy = my * cr - mz * sr
    decl = 0.0
    if e[E_MAG_EARTH_KNOWN] > 0.5:
        decl = math.atan2(e[E_MAG_EARTH + 1], e[E_MAG_EARTH])
    yaw = math.atan2(-hy, hx) + decl
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    c_r, s_r = math.cos(0.5 * roll), math.sin(0.5 * roll)
    c_p, s_p = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    e[E_Q] = c_r * c_p * cy + s_r * s_p * sy
    e[E_Q + 1] = s_r * c_p * cy - c_r * s_p * sy
    e[E_Q + 2] = c_r * s_p * cy + s_r * c_p * sy
    e[E_Q + 3] = c_r * c_p * sy - s_r * s_p * cy
    if e[E_MAG_EARTH_KNOWN] < 0.5:
        # earth field: the reading rotated to NED with this attitude (heading = magnetic north)
        r = np.empty((3, 3))
        _rot(e, r)
        for i in range(3):
            e[E_MAG_EARTH + i] = r[i, 0] * mx + r[i, 1] * my + r[i, 2] * mz
        e[E_MAG_EARTH_KNOWN] = 1.0
    # The covariance of the alignment: from PX4's initial attitude uncertainty (EKF2_ANGERR_INIT),
    # the averaged readings fused as measurements of gravity (with the accelerometer bias) and of the
    # earth field, each with its white noise over the samples averaged. What that leaves is what a
    # static start knows: the tilt to the accelerometer bias over g, correlated with that bias, and
    # the heading to the averaged magnetometer noise over the horizontal field.
    for i in range(3):
        _pset(e, DTH + i, DTH + i, e[E_NOISE + NZ_ANGERR_INIT] ** 2)
    gravity = np.array((0.0, 0.0, -GRAVITY))
    f_mean = np.array((fx, fy, fz))
    m_mean = np.array((mx, my, mz))
    _fuse_vector(e, gravity, f_mean, e[E_NOISE + NZ_ACCEL] ** 2 / n, 1e6, -1, True)
    mag_earth = e[E_MAG_EARTH : E_MAG_EARTH + 3]  # a view: the fusion does not write it
    _fuse_vector(e, mag_earth, m_mean, e[E_NOISE + NZ_MAG] ** 2 / n, 1e6, -1, False)
    e[E_ALIGNED] = 1.0


@njit
def set_attitude(e: np.ndarray, q: np.ndarray, sigma_rad: float) -> None:
    """Force the attitude with an uncertainty [rad] per axis (skips the alignment; for tests of the
    convergence from a wrong attitude)."""
    for i in range(4):
        e[E_Q + i] = q[i]
    for i in range(3):
        for j in range(N_ERR):
            _pset(e, DTH + i, j, 0.0)
            _pset(e, j, DTH + i, 0.0)
        _pset(e, DTH + i, DTH + i, sigma_rad * sigma_rad)
    e[E_ALIGNED] = 1.0


@njit
def _fp_rows(
    p: np.ndarray, ft: np.ndarray, i: int, fa0: float, fa1: float, fa2: float, fva0: float, fva1: float,
    fva2: float, fvb0: float, fvb1: float, fvb2: float, dt: float,
) -> None:  # fmt: skip
    """Rows ``DTH + i``, ``DV + i``, ``DP + i``, ``DBG + i``, ``DBA + i`` of F P into the columns of
    ``ft`` = (F P)^T, from row ``i`` of F's blocks fa, fva, fvb (see :func:`_predict`).

    Each element sums the terms of the dense product that skips F's zeros, in F's column order,
    from 0.0 (the same floats); the column index runs innermost, over P's contiguous rows."""
    mdt = -dt
    for j in range(N_ERR):
        acc = 0.0  # dθ row: fa, then -dt at dbg
        if fa0 != 0.0:
            acc += fa0 * p[DTH, j]
        if fa1 != 0.0:
            acc += fa1 * p[DTH + 1, j]
        if fa2 != 0.0:
            acc += fa2 * p[DTH + 2, j]
        ft[j, DTH + i] = acc + mdt * p[DBG + i, j]
        acc = 0.0  # dv row: fva, 1 at dv, fvb
        if fva0 != 0.0:
            acc += fva0 * p[DTH, j]
        if fva1 != 0.0:
            acc += fva1 * p[DTH + 1, j]
        if fva2 != 0.0:
            acc += fva2 * p[DTH + 2, j]
        acc += p[DV + i, j]
        if fvb0 != 0.0:
            acc += fvb0 * p[DBA, j]
        if fvb1 != 0.0:
            acc += fvb1 * p[DBA + 1, j]
        if fvb2 != 0.0:
            acc += fvb2 * p[DBA + 2, j]
        ft[j, DV + i] = acc
        ft[j, DP + i] = (0.0 + dt * p[DV + i, j]) + p[DP + i, j]  # dp row: dt at dv, 1 at dp
        ft[j, DBG + i] = 0.0 + p[DBG + i, j]
        ft[j, DBA + i] = 0.0 + p[DBA + i, j]


@njit
def _fpft_rows(
    p: np.ndarray, ft: np.ndarray, jj: int, fa0: float, fa1: float, fa2: float, fva0: float, fva1: float,
    fva2: float, fvb0: float, fvb1: float, fvb2: float, dt: float,
) -> None:  # fmt: skip
    """Elements (i, j <= i) and (j, i) of F P F^T = (F P) F^T for the rows j = ``DTH + jj``,
    ``DV + jj`` of F into ``p``, from ``ft`` = (F P)^T: the sums of the dense product that skips F's
    zeros, in F's column order, from 0.0; ``i`` innermost, over ``ft``'s contiguous rows."""
    mdt = -dt
    j = DTH + jj
    for i in range(j + 1):
        acc = 0.0
        if fa0 != 0.0:
            acc += ft[DTH, i] * fa0
        if fa1 != 0.0:
            acc += ft[DTH + 1, i] * fa1
        if fa2 != 0.0:
            acc += ft[DTH + 2, i] * fa2
        acc += ft[DBG + jj, i] * mdt
        p[i, j] = acc
        p[j, i] = acc
    j = DV + jj
    for i in range(j + 1):
        acc = 0.0
        if fva0 != 0.0:
            acc += ft[DTH, i] * fva0
        if fva1 != 0.0:
            acc += ft[DTH + 1, i] * fva1
        if fva2 != 0.0:
            acc += ft[DTH + 2, i] * fva2
        acc += ft[DV + jj, i]
        if fvb0 != 0.0:
            acc += ft[DBA, i] * fvb0
        if fvb1 != 0.0:
            acc += ft[DBA + 1, i] * fvb1
        if fvb2 != 0.0:
            acc += ft[DBA + 2, i] * fvb2
        p[i, j] = acc
        p[j, i] = acc


@njit
def _predict(e: np.ndarray, g: np.ndarray, f: np.ndarray, dt: float) -> None:
    """Strapdown and covariance prediction over ``dt`` [s] with gyro ``g`` and specific force ``f``."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_elements(e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3])
    wx, wy, wz = g[0] - e[E_BG], g[1] - e[E_BG + 1], g[2] - e[E_BG + 2]
    ax, ay, az = f[0] - e[E_BA], f[1] - e[E_BA + 1], f[2] - e[E_BA + 2]
    e[E_RATES], e[E_RATES + 1], e[E_RATES + 2] = wx, wy, wz
    e[E_ACCEL], e[E_ACCEL + 1], e[E_ACCEL + 2] = ax, ay, az
    an0 = r00 * ax + r01 * ay + r02 * az
    an1 = r10 * ax + r11 * ay + r12 * az
    an2 = r20 * ax + r21 * ay + r22 * az
    an2 += GRAVITY
    e[E_POS] += e[E_VEL] * dt + 0.5 * an0 * dt * dt
    e[E_VEL] += an0 * dt
    e[E_POS + 1] += e[E_VEL + 1] * dt + 0.5 * an1 * dt * dt
    e[E_VEL + 1] += an1 * dt
    e[E_POS + 2] += e[E_VEL + 2] * dt + 0.5 * an2 * dt * dt
    e[E_VEL + 2] += an2 * dt
    _rotate_q(e, wx * dt, wy * dt, wz * dt)
    # error dynamics F = I + A dt:
    #   dθ' = -[w]x dθ - dbg ; dv' = -R [a]x dθ - R dba ; dp' = dv
    # F's blocks that are not 0 or ±I dt: fa = I - [w]x dt (rows dθ, columns dθ), fva = -R [a]x dt
    # (rows dv, columns dθ), fvb = -R dt (rows dv, columns dba), passed row by row as scalars;
    # R [a]x row i, with [a]x = [[0,-az,ay],[az,0,-ax],[-ay,ax,0]]:
    #   (ri1 az - ri2 ay, -ri0 az + ri2 ax, ri0 ay - ri1 ax)
    p = e[E_P : E_P + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    # F P F^T on F's structure. Each element sums exactly the terms of the dense product that skips
    # the zeros of F, in F's column order, from 0.0: the same floats as that product, at a fraction
    # of its cost (it was a third of the estimator's time). F P is kept transposed so that both
    # products run over contiguous rows; the blocks of F as scalars: one allocation per prediction
    ft = np.empty((N_ERR, N_ERR))  # (F P)^T
    fa00, fa01, fa02 = 1.0, wz * dt, -wy * dt
    fa10, fa11, fa12 = -wz * dt, 1.0, wx * dt
    fa20, fa21, fa22 = wy * dt, -wx * dt, 1.0
    v00, v01, v02 = -(r01 * az - r02 * ay) * dt, -(-r00 * az + r02 * ax) * dt, -(r00 * ay - r01 * ax) * dt
    v10, v11, v12 = -(r11 * az - r12 * ay) * dt, -(-r10 * az + r12 * ax) * dt, -(r10 * ay - r11 * ax) * dt
    v20, v21, v22 = -(r21 * az - r22 * ay) * dt, -(-r20 * az + r22 * ax) * dt, -(r20 * ay - r21 * ax) * dt
    b00, b01, b02 = -r00 * dt, -r01 * dt, -r02 * dt
    b10, b11, b12 = -r10 * dt, -r11 * dt, -r12 * dt
    b20, b21, b22 = -r20 * dt, -r21 * dt, -r22 * dt
    _fp_rows(p, ft, 0, fa00, fa01, fa02, v00, v01, v02, b00, b01, b02, dt)
    _fp_rows(p, ft, 1, fa10, fa11, fa12, v10, v11, v12, b10, b11, b12, dt)
    _fp_rows(p, ft, 2, fa20, fa21, fa22, v20, v21, v22, b20, b21, b22, dt)
    nz = E_NOISE
    qg = (e[nz + NZ_GYRO] ** 2) * dt * dt
    qa = (e[nz + NZ_ACCEL] ** 2) * dt * dt
    qbg = (e[nz + NZ_GYRO_BIAS] * dt) ** 2
    qba = (e[nz + NZ_ACCEL_BIAS] * dt) ** 2
    # (F P) F^T: element (i, j) from row j of F, the upper triangle, mirrored
    _fpft_rows(p, ft, 0, fa00, fa01, fa02, v00, v01, v02, b00, b01, b02, dt)
    _fpft_rows(p, ft, 1, fa10, fa11, fa12, v10, v11, v12, b10, b11, b12, dt)
    _fpft_rows(p, ft, 2, fa20, fa21, fa22, v20, v21, v22, b20, b21, b22, dt)
    for j in range(DP, N_ERR):  # dp rows: dt at dv, 1 at dp; the biases: 1
        jj = j - DP
        for i in range(j + 1):
            if j < DBG:
                acc = (0.0 + ft[DV + jj, i] * dt) + ft[DP + jj, i]
            else:
                acc = 0.0 + ft[j, i]
            p[i, j] = acc
            p[j, i] = acc
    for i in range(3):
        p[DTH + i, DTH + i] += qg
        p[DV + i, DV + i] += qa
        p[DBG + i, DBG + i] += qbg
        p[DBA + i, DBA + i] += qba


@njit
def _fuse(e: np.ndarray, h: np.ndarray, innov: float, var: float, gate: float, ch: int) -> float:
    """One scalar measurement with row ``h`` (15), innovation, noise variance; gated.

    Returns the test ratio (> 1: rejected and counted on channel ``ch``; ``ch`` < 0: not counted).
    """
    p = e[E_P : E_P + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    ph = np.zeros(N_ERR)
    for j in range(N_ERR):
        hj = h[j]
        if hj != 0.0:
            for i in range(N_ERR):
                ph[i] += p[i, j] * hj
    s = var
    for i in range(N_ERR):
        s += h[i] * ph[i]
    ratio = innov * innov / (gate * gate * s)
    if ch >= 0 and ratio > e[E_TEST + ch]:
        e[E_TEST + ch] = ratio
    if ratio > 1.0 or not math.isfinite(ratio):
        if ch >= 0:
            e[E_REJ + ch] += 1.0
        return ratio
    if ch >= 0:
        e[E_FUSED + ch] += 1.0
    # the gain k = ph / s replaces ph in place, row by row: row i of the update reads ph[j >= i] only
    for i in range(N_ERR):
        ki = ph[i] / s
        for j in range(i, N_ERR):
            v = p[i, j] - ki * ph[j]
            p[i, j] = v
            p[j, i] = v
        ph[i] = ki
    k = ph
    for i in range(N_ERR):
        if p[i, i] < 1e-12:
            p[i, i] = 1e-12
    # the correction dx = k innov
    _rotate_q(e, k[DTH] * innov, k[DTH + 1] * innov, k[DTH + 2] * innov)
    for i in range(3):
        e[E_VEL + i] += k[DV + i] * innov
        e[E_POS + i] += k[DP + i] * innov
        e[E_BG + i] += k[DBG + i] * innov
        e[E_BA + i] += k[DBA + i] * innov
    return ratio


@njit
def _fuse_vector(
    e: np.ndarray, ref_ned: np.ndarray, meas: np.ndarray, var: float, gate: float, ch: int, accel: bool
) -> None:
    """A body-frame reading of a known NED vector (the earth field; gravity, with the accelerometer
    bias when ``accel``), one axis at a time: predicted R^T ref (+ bias)."""
    h = np.zeros(N_ERR)
    n0, n1, n2 = ref_ned[0], ref_ned[1], ref_ned[2]
    for axis in range(3):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_elements(e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3])
        mb0 = r00 * n0 + r10 * n1 + r20 * n2
        mb1 = r01 * n0 + r11 * n1 + r21 * n2
        mb2 = r02 * n0 + r12 * n1 + r22 * n2
        # d(R^T ref)/d(dθ) = [R^T ref]x
        h[:] = 0.0
        if axis == 0:
            h[DTH + 1], h[DTH + 2] = -mb2, mb1
            predicted = mb0
        elif axis == 1:
            h[DTH], h[DTH + 2] = mb2, -mb0
            predicted = mb1
        else:
            h[DTH], h[DTH + 1] = -mb1, mb0
            predicted = mb2
        if accel:
            h[DBA + axis] = 1.0
            predicted += e[E_BA + axis]
        _fuse(e, h, meas[axis] - predicted, var, gate, ch)


@njit
def _fuse_mag(e: np.ndarray, m: np.ndarray) -> None:
    e[E_TEST + CH_MAG] = 0.0
    mag_earth = e[E_MAG_EARTH : E_MAG_EARTH + 3]  # a view: the fusion does not write it
    _fuse_vector(e, mag_earth, m, e[E_NOISE + NZ_MAG] ** 2, e[E_NOISE + NZ_GATE_MAG], CH_MAG, False)


@njit
def _fuse_height(e: np.ndarray, height_m: float, var: float, gate: float, ch: int) -> None:
    h = np.zeros(N_ERR)
    h[DP + 2] = -1.0
    e[E_TEST + ch] = 0.0
    _fuse(e, h, height_m + e[E_POS + 2], var, gate, ch)


@njit
def _vibration(e: np.ndarray, g: np.ndarray, f: np.ndarray, dt: float) -> None:
    a = min(dt / _VIBE_TAU_S, 1.0)
    gv = 0.0
    for i in range(3):
        e[E_ACC_LP + i] += a * (f[i] - e[E_ACC_LP + i])
        d = f[i] - e[E_ACC_LP + i]
        e[E_VIBE + i] = math.sqrt(max(e[E_VIBE + i] ** 2 + a * (d * d - e[E_VIBE + i] ** 2), 0.0))
        e[E_GYRO_LP + i] += a * (g[i] - e[E_GYRO_LP + i])
        dg = g[i] - e[E_GYRO_LP + i]
        gv += dg * dg
    e[E_GYRO_VIBE] = math.sqrt(max(e[E_GYRO_VIBE] ** 2 + a * (gv - e[E_GYRO_VIBE] ** 2), 0.0))


@njit
def ekf_sensor_step(e: np.ndarray, hs: np.ndarray) -> None:
    """One HIL_SENSOR array record (``HS_*``): predict on a new IMU reading, fuse mag and baro."""
    flags = int(hs[HS_FIELDS])
    t = hs[HS_TIME]
    g = hs[HS_GYRO : HS_GYRO + 3]
    f = hs[HS_ACCEL : HS_ACCEL + 3]
    if flags & HIL_ACCEL_GYRO == HIL_ACCEL_GYRO:
        # stuck gyro: a noisy sensor never repeats its reading bit for bit
        if g[0] == e[E_GYRO_PREV] and g[1] == e[E_GYRO_PREV + 1] and g[2] == e[E_GYRO_PREV + 2]:
            e[E_GYRO_SAME] += 1.0
            if e[E_GYRO_SAME] >= STUCK_SAMPLES:
                e[E_GYRO_STUCK] = 1.0
        else:
            e[E_GYRO_SAME] = 0.0
        for i in range(3):
            e[E_GYRO_PREV + i] = g[i]
        if e[E_ALIGNED] < 0.5:
            for i in range(3):
                e[E_ALIGN_ACC + i] += f[i]
                e[E_ALIGN_MAG + i] += hs[HS_MAG + i]
            e[E_N_ALIGN] += 1.0
            for i in range(3):
                e[E_RATES + i] = g[i]
            if e[E_N_ALIGN] >= ALIGN_SAMPLES:
                _align(e)
            e[E_LAST_T] = t
            if e[E_BARO_REF_SET] < 0.5 and flags & HIL_BARO:
                e[E_BARO_REF] = hs[HS_PRESSURE_ALT]
                e[E_BARO_REF_SET] = 1.0
            return
        dt = (t - e[E_LAST_T]) * 1e-6 if e[E_LAST_T] >= 0.0 else 0.0
        e[E_LAST_T] = t
        if 0.0 < dt < 0.1:
            _predict(e, g, f, dt)
            _vibration(e, g, f, dt)
    if e[E_ALIGNED] < 0.5:
        return
    if flags & HIL_MAG == HIL_MAG:
        for i in range(3):
            e[E_MAG_LAST + i] = hs[HS_MAG + i]
        _fuse_mag(e, hs[HS_MAG : HS_MAG + 3])
    if flags & HIL_BARO == HIL_BARO:
        if e[E_BARO_REF_SET] < 0.5:
            e[E_BARO_REF] = hs[HS_PRESSURE_ALT] + e[E_POS + 2]
            e[E_BARO_REF_SET] = 1.0
        var = e[E_NOISE + NZ_BARO] ** 2
        height = hs[HS_PRESSURE_ALT] - e[E_BARO_REF]
        rej = e[E_REJ + CH_BARO]
        _fuse_height(e, height, var, e[E_NOISE + NZ_GATE_BARO], CH_BARO)
        if e[E_REJ + CH_BARO] == rej:
            e[E_BARO_REJ_SINCE] = -1.0
        elif e[E_BARO_REJ_SINCE] < 0.0:
            e[E_BARO_REJ_SINCE] = t
        elif t - e[E_BARO_REJ_SINCE] > HGT_RESET_US:
            _reset_height(e, height, var)
        if e[E_ORIGIN_SET] < 0.5:
            _fuse_fake_position(e, 0.0, 0.0)
        elif t - e[E_LAST_POS_T] > e[E_NOISE + NZ_NOAID_TOUT]:
            if e[E_FAKE_ACTIVE] < 0.5:
                e[E_FAKE_POS], e[E_FAKE_POS + 1] = e[E_POS], e[E_POS + 1]
                e[E_FAKE_ACTIVE] = 1.0
            _fuse_fake_position(e, e[E_FAKE_POS], e[E_FAKE_POS + 1])


@njit
def _reset_height(e: np.ndarray, height_m: float, var: float) -> None:
    """The vertical position onto a measured height (its covariance row and column reset)."""
    e[E_POS + 2] = -height_m
    for i in range(N_ERR):
        _pset(e, DP + 2, i, 0.0)
        _pset(e, i, DP + 2, 0.0)
    _pset(e, DP + 2, DP + 2, var)
    e[E_BARO_REJ_SINCE] = -1.0


@njit
def _fuse_fake_position(e: np.ndarray, north_m: float, east_m: float) -> None:
    h = np.zeros(N_ERR)
    meas = (north_m, east_m)
    for axis in range(2):
        h[:] = 0.0
        h[DP + axis] = 1.0
        _fuse(e, h, meas[axis] - e[E_POS + axis], _FAKE_POS_SIGMA**2, 1e6, CH_POS)


@njit
def ekf_fuse_gps(
    e: np.ndarray,
    t_us: float,
    north_m: float,
    east_m: float,
    vel: np.ndarray,
    eph_m: float,
    sacc_m_s: float,
) -> None:
    """GPS N/E position [m] about the origin and N/E/D velocity [m/s], with accuracies [m], [m/s]."""
    if e[E_ALIGNED] < 0.5:
        return
    nz = E_NOISE
    if t_us - e[E_LAST_POS_T] > e[E_NOISE + NZ_NOAID_TOUT]:
        # back after dead reckoning / fake position: reset onto the fix (PX4 does, on regaining GPS)
        ekf_reset_horizontal(e, north_m, east_m, vel, eph_m)
        e[E_LAST_POS_T] = e[E_LAST_VEL_T] = t_us
        e[E_FAKE_ACTIVE] = 0.0
        return
    pvar = max(eph_m, e[nz + NZ_GPS_POS]) ** 2
    vvar = max(sacc_m_s, e[nz + NZ_GPS_VEL]) ** 2
    if _fuse_direct(e, DV, E_VEL, vel, vvar, e[nz + NZ_GATE_VEL], CH_VEL):
        e[E_LAST_VEL_T] = t_us
    if _fuse_direct(e, DP, E_POS, np.array((north_m, east_m)), pvar, e[nz + NZ_GATE_POS], CH_POS):
        e[E_LAST_POS_T] = t_us


@njit
def _fuse_direct(
    e: np.ndarray, first: int, nominal: int, meas: np.ndarray, var: float, gate: float, ch: int
) -> bool:
    """Direct measurements ``meas`` of the nominal state at ``e[nominal:]`` (error-state components
    from ``first``), noise variance ``var``, gated as a whole (PX4: the N/E position pair, the
    velocity triple): one bad axis rejects all, counted once on channel ``ch``. True if fused."""
    ratio = 0.0
    for axis in range(meas.shape[0]):
        r = _test_ratio(e, first + axis, meas[axis] - e[nominal + axis], var, gate)
        if r > ratio or math.isnan(r):  # a NaN stays
            ratio = r
    e[E_TEST + ch] = ratio
    if not ratio <= 1.0:
        e[E_REJ + ch] += 1.0
        return False
    h = np.zeros(N_ERR)
    for axis in range(meas.shape[0]):
        h[:] = 0.0
        h[first + axis] = 1.0
        _fuse(e, h, meas[axis] - e[nominal + axis], var, 1e6, ch)
    return True


@njit
def _test_ratio(e: np.ndarray, i: int, innov: float, var: float, gate: float) -> float:
    """innov² / (gate² (P_ii + var)) of a measurement of error-state component ``i``."""
    return innov * innov / (gate * gate * (_pget(e, i, i) + var))


@njit
def ekf_reset_horizontal(e: np.ndarray, north_m: float, east_m: float, vel: np.ndarray, eph_m: float) -> None:
    """Reset the N/E position and the velocity to a GPS fix (at the origin's setting)."""
    for axis in range(2):
        e[E_POS + axis] = (north_m, east_m)[axis]
    for axis in range(3):
        e[E_VEL + axis] = vel[axis]
    for i in range(N_ERR):
        for a in (DP, DP + 1, DV, DV + 1, DV + 2):
            _pset(e, a, i, 0.0)
            _pset(e, i, a, 0.0)
    v = max(eph_m, e[E_NOISE + NZ_GPS_POS]) ** 2
    _pset(e, DP, DP, v)
    _pset(e, DP + 1, DP + 1, v)
    for a in range(3):
        _pset(e, DV + a, DV + a, e[E_NOISE + NZ_GPS_VEL] ** 2)
    e[E_ORIGIN_SET] = 1.0
