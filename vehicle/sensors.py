"""Simulated sensors: IMU (accelerometer + gyro), magnetometer, barometer, GPS and battery monitor.

``SensorSuite.sample(truth)`` turns a :class:`~vehicle.truth.GroundTruth` snapshot into a
:class:`SensorSample` (SI units). Which sensors produce a new reading is decided by integer time only:
a sensor with rate r [Hz] fires when ``truth.time_us`` enters a new multiple of ``1_000_000 // r`` µs
(so the first call always fires every sensor, e.g. at t = 0). Between readings a sensor's values are
held. The accelerometer reads the mean specific force since its previous reading (the velocity
change over the IMU period, as an integrating IMU and PX4's delta velocities give it), not the last
physics step's acceleration: a velocity step (touchdown) counts once. All randomness (constant
IMU biases drawn once at construction, white noise per reading, the Gauss-Markov biases of GPS,
baro and magnetometer) comes from the ``numpy.random.Generator`` given to the suite, so the same
seed and truth sequence give identical samples.

GPS position, baro pressure and the magnetometer carry, besides white noise, a slowly wandering bias:
a first-order Gauss-Markov process (a random walk pulled back to zero with time constant tau), as
PX4's Gazebo sensor plugins model them (``gazebo_gps_plugin``: bias random walk with a 60 s
correlation time; ``gazebo_magnetometer_plugin``: Maybeck's exact discretisation). Per reading of
period T: ``b <- phi b + sigma sqrt(1 - phi^2) w`` with ``phi = exp(-T / tau)``, so ``sigma`` is the
bias's stationary std dev (it starts at 0). A real receiver's position error is such a slow bias
with little white noise on top; white noise of 0.3 m at 10 Hz instead reads to EKF2 as ~0.3 m/s of
drift and fails its preflight GPS drift check.

The model itself is one compiled function, :func:`sense`, over flat arrays (the tables
``TRUTH_LAYOUT``, ``SAMPLE_LAYOUT``, ``SENSOR_STATE_LAYOUT`` below, ``common.layout``; their offsets
``TV_*``, ``SV_*``, ``SS_*``); ``SensorSuite.sample_state`` feeds it straight from the physics kernel's
arrays, and the white noise is drawn from the Generator in blocks (the same sequence of normals as
drawing them one reading at a time).

Frames: world NED, body FRD, quaternion (w, x, y, z) body -> NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from common.jit import njit
from common.layout import Layout
from common.schema import FieldSpec, Range, check_value
from powertrain.thermal import KELVIN_OFFSET
from vehicle.geomag import px4_wmm_field
from vehicle.layout import (
    A_ACC,
    A_CUT,
    A_FCELL_V,
    A_IBAT,
    A_VBUS,
    P_BAT_CAP,
    P_BAT_NS,
    P_FCELL,
    P_T_AMB,
    P_WIND,
    X_DT_BAT,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_VEL,
)
from vehicle.rigid_body import dcm_elements
from vehicle.truth import GroundTruth
from vehicle.world import (
    ISA_RHO0_KG_M3,
    STANDARD_GRAVITY,
    GeodeticOrigin,
    MagneticField,
    isa_density_kg_m3,
    isa_pressure_altitude_m,
    isa_pressure_pa,
    isa_temperature_k,
    magnetic_field_ned_gauss,
    ned_to_geodetic_deg,
)

_KELVIN_OFFSET = 273.15  # [K] 0 degC
_MAX_RATE_HZ = 1_000_000  # [Hz] a period must be at least 1 µs
# [degC] a pack without a thermal model (the airframe has no [thermal] section) sits at the ambient,
# which is this unless the scenario's [environment] temperature_c says otherwise
BATTERY_TEMPERATURE_C = 25.0

# --- truth vector: what the sensor model reads (SI; frames as in GroundTruth) ----------------------
TRUTH_LAYOUT = Layout(
    (
        ("pos", 3, "m, NED"),
        ("vel", 3, "m/s, NED"),
        ("acc", 3, "m/s^2, NED"),  # kinematic acceleration
        ("quat", 4, "-"),  # body FRD -> NED
        ("omega", 3, "rad/s, FRD"),
        ("wind", 3, "m/s, NED"),
        ("vbat", 1, "V"),  # pack terminal voltage
        ("ibat", 1, "A"),  # pack current
        ("cap", 1, "C"),  # pack capacity
        ("cells", 1, "-"),  # cells in series
        ("temp", 1, "degC"),  # pack temperature
        ("cut", 1, "-"),  # 1.0 when the pack's protection is open
        ("failed_cell", 1, "-"),  # 1..n_s: a failed cell (vehicle/power_failures.py); 0 = none
        ("failed_cell_v", 1, "V"),  # its terminal voltage
    )
)
TV_POS = TRUTH_LAYOUT["pos"]
TV_VEL = TRUTH_LAYOUT["vel"]
TV_ACC = TRUTH_LAYOUT["acc"]
TV_QUAT = TRUTH_LAYOUT["quat"]
TV_OMEGA = TRUTH_LAYOUT["omega"]
TV_WIND = TRUTH_LAYOUT["wind"]
TV_VBAT = TRUTH_LAYOUT["vbat"]
TV_IBAT = TRUTH_LAYOUT["ibat"]
TV_CAP = TRUTH_LAYOUT["cap"]
TV_CELLS = TRUTH_LAYOUT["cells"]
TV_TEMP = TRUTH_LAYOUT["temp"]
TV_CUT = TRUTH_LAYOUT["cut"]
TV_FAILED_CELL = TRUTH_LAYOUT["failed_cell"]
TV_FAILED_CELL_V = TRUTH_LAYOUT["failed_cell_v"]
TV_SIZE = TRUTH_LAYOUT.size

# --- sample vector: a SensorSample as floats (held values stay in place between readings) ---------
SAMPLE_LAYOUT = Layout(
    (
        ("accel_gyro_new", 1, "-"),  # 1.0 / 0.0 flags of this sample
        ("mag_new", 1, "-"),
        ("baro_new", 1, "-"),
        ("gps_new", 1, "-"),
        ("battery_new", 1, "-"),
        ("accel", 3, "m/s^2, FRD"),
        ("gyro", 3, "rad/s, FRD"),
        ("mag", 3, "gauss, FRD"),
        ("pressure", 1, "Pa"),
        ("temperature", 1, "degC"),
        ("pressure_alt", 1, "m AMSL"),
        ("gps_lat", 1, "deg"),
        ("gps_lon", 1, "deg"),
        ("gps_alt", 1, "m AMSL"),
        ("gps_vel", 3, "m/s, NED"),
        ("gps_speed", 1, "m/s"),
        ("gps_cog", 1, "deg"),
        ("bat_v", 1, "V"),
        ("bat_i", 1, "A"),
        ("bat_consumed_mah", 1, "mAh"),
        ("bat_energy_j", 1, "J"),
        ("bat_remaining", 1, "%"),
        ("truth_quat", 4, "-"),
        ("truth_rates", 3, "rad/s, FRD"),
        ("truth_lat", 1, "deg"),
        ("truth_lon", 1, "deg"),
        ("truth_alt", 1, "m AMSL"),
        ("truth_vel", 3, "m/s, NED"),
        ("truth_accel", 3, "m/s^2, FRD"),  # specific force
        ("truth_tas", 1, "m/s"),
        ("truth_ias", 1, "m/s"),
        ("bat_failed_cell_v", 1, "V"),  # measured voltage of the failed cell (TV_FAILED_CELL), if any
    )
)
SV_ACCEL_GYRO_NEW = SAMPLE_LAYOUT["accel_gyro_new"]
SV_MAG_NEW = SAMPLE_LAYOUT["mag_new"]
SV_BARO_NEW = SAMPLE_LAYOUT["baro_new"]
SV_GPS_NEW = SAMPLE_LAYOUT["gps_new"]
SV_BATTERY_NEW = SAMPLE_LAYOUT["battery_new"]
SV_ACCEL = SAMPLE_LAYOUT["accel"]
SV_GYRO = SAMPLE_LAYOUT["gyro"]
SV_MAG = SAMPLE_LAYOUT["mag"]
SV_PRESSURE = SAMPLE_LAYOUT["pressure"]
SV_TEMPERATURE = SAMPLE_LAYOUT["temperature"]
SV_PRESSURE_ALT = SAMPLE_LAYOUT["pressure_alt"]
SV_GPS_LAT = SAMPLE_LAYOUT["gps_lat"]
SV_GPS_LON = SAMPLE_LAYOUT["gps_lon"]
SV_GPS_ALT = SAMPLE_LAYOUT["gps_alt"]
SV_GPS_VEL = SAMPLE_LAYOUT["gps_vel"]
SV_GPS_SPEED = SAMPLE_LAYOUT["gps_speed"]
SV_GPS_COG = SAMPLE_LAYOUT["gps_cog"]
SV_BAT_V = SAMPLE_LAYOUT["bat_v"]
SV_BAT_I = SAMPLE_LAYOUT["bat_i"]
SV_BAT_CONSUMED_MAH = SAMPLE_LAYOUT["bat_consumed_mah"]
SV_BAT_ENERGY_J = SAMPLE_LAYOUT["bat_energy_j"]
SV_BAT_REMAINING = SAMPLE_LAYOUT["bat_remaining"]
SV_TRUTH_QUAT = SAMPLE_LAYOUT["truth_quat"]
SV_TRUTH_RATES = SAMPLE_LAYOUT["truth_rates"]
SV_TRUTH_LAT = SAMPLE_LAYOUT["truth_lat"]
SV_TRUTH_LON = SAMPLE_LAYOUT["truth_lon"]
SV_TRUTH_ALT = SAMPLE_LAYOUT["truth_alt"]
SV_TRUTH_VEL = SAMPLE_LAYOUT["truth_vel"]
SV_TRUTH_ACCEL = SAMPLE_LAYOUT["truth_accel"]
SV_TRUTH_TAS = SAMPLE_LAYOUT["truth_tas"]
SV_TRUTH_IAS = SAMPLE_LAYOUT["truth_ias"]
SV_BAT_FAILED_CELL_V = SAMPLE_LAYOUT["bat_failed_cell_v"]
SV_SIZE = SAMPLE_LAYOUT.size

# --- injected failure types (MAVLink FAILURE_TYPE; what each one does, in the README) ----------------
FAILURE_OK, FAILURE_OFF, FAILURE_STUCK, FAILURE_GARBAGE, FAILURE_WRONG = 0, 1, 2, 3, 4
FAILURE_SLOW, FAILURE_DELAYED, FAILURE_INTERMITTENT = 5, 6, 7
SLOW_FACTOR = 10  # slow: one reading in ten is new (GPS 1 Hz, baro 5 Hz, mag 10 Hz, IMU 25 Hz)
DELAY_SAMPLES = 8  # delayed: what the sensor read 8 readings ago (GPS 0.8 s, baro 0.16 s, IMU 32 ms)
INTERMITTENT_DROP = 0.5  # intermittent: each reading lost (IMU: held) with this probability
LCG_A, LCG_C, LCG_M = 1664525.0, 1013904223.0, 4294967296.0  # Numerical Recipes' LCG: exact in float64
LCG_SEED = 2463534242.0
# garbage: uniform over the sensor's full scale (MPU-6000 class IMU: 2000 deg/s, 16 g; HMC5883-class
# mag +-4 gauss; an MS5611 baro's 10..120 kPa range, narrowed to where the ISA inverts; GPS anywhere)
GARBAGE_GYRO_RAD_S = 34.9
GARBAGE_ACCEL_M_S2 = 156.9
GARBAGE_MAG_GAUSS = 4.0
GARBAGE_PRESSURE_PA = (30000.0, 110000.0)
# wrong: consistent offsets. GPS as PX4's simulation FailureInjection (lat/lon +1 deg, alt +100 m,
# velocity +5 N, -8 E, +2 D m/s); the others ours: a gyro bias of 0.1 rad/s, an accelerometer
# offset of 1 m/s^2 (x, y, z), a magnetometer rotated 90 deg about z (a mis-mounted compass), a baro
# reading 10 hPa high (about 85 m low)
WRONG_GYRO_RAD_S = 0.1
WRONG_ACCEL_M_S2 = 1.0
WRONG_BARO_PA = 1000.0
WRONG_GPS_DEG = 1.0
WRONG_GPS_ALT_M = 100.0
WRONG_GPS_VEL = (5.0, -8.0, 2.0)

# --- sensor state: rates, noise levels, biases, counters (one float array per suite) ---------------
SENSOR_STATE_LAYOUT = Layout(
    (
        (
            "k",
            5,
            "-",
        ),  # index of the period each sensor last fired in (-1 never): imu, mag, baro, gps, battery
        ("period", 5, "µs"),  # periods, same order
        ("last_t", 1, "µs"),  # time of the last sample (-1 none)
        ("last_bat_t", 1, "µs"),  # time of the last battery reading (-1 none)
        ("bat_consumed_c", 1, "C"),  # coulomb counter of the measured current
        ("bat_energy_j", 1, "J"),
        ("accel_bias", 3, "m/s^2, FRD"),
        ("gyro_bias", 3, "rad/s, FRD"),
        ("mag_ned", 3, "gauss, NED"),  # Earth field
        (
            "sigma",
            9,
            "-",
        ),  # noise std devs: accel, gyro, mag, baro, gps h, gps v, gps vel, battery v, battery i
        ("origin", 5, "-"),  # lat0 [deg], lon0 [deg], alt0 [m], M [m/rad], N cos lat0 [m/rad]
        ("noise_pos", 1, "-"),  # next unused standard normal in the noise block
        ("gps_bias", 3, "m, NED"),  # Gauss-Markov position bias
        ("baro_bias", 1, "Pa"),
        ("mag_bias", 3, "gauss, FRD"),
        (
            "gm",
            7,
            "-",
        ),  # per-reading Gauss-Markov factors: phi gps, q gps h, q gps v, phi baro, q baro, phi mag, q mag
        # injected failures (MAVLink FAILURE_TYPE: 0 ok, 1 off, 2 stuck, 3 garbage, 4 wrong, 5 slow,
        # 6 delayed, 7 intermittent): gyro, accel, mag, baro, gps
        ("failure", 5, "-"),
        ("failure_count", 5, "-"),  # readings due since the failure began
        ("failure_rng", 1, "-"),  # LCG state of garbage and intermittent readings (not the noise stream)
        ("failure_ring", 5 * DELAY_SAMPLES * 6, "-"),  # delayed: the last DELAY_SAMPLES readings, 6 each
        ("imu_t", 1, "µs"),  # time of the last IMU reading (-1 none)
        ("imu_vel", 3, "m/s, NED"),  # the velocity then (the accelerometer reads the mean since)
    )
)
SS_K = SENSOR_STATE_LAYOUT["k"]
SS_PERIOD = SENSOR_STATE_LAYOUT["period"]
SS_LAST_T = SENSOR_STATE_LAYOUT["last_t"]
SS_LAST_BAT_T = SENSOR_STATE_LAYOUT["last_bat_t"]
SS_BAT_CONSUMED_C = SENSOR_STATE_LAYOUT["bat_consumed_c"]
SS_BAT_ENERGY_J = SENSOR_STATE_LAYOUT["bat_energy_j"]
SS_ACCEL_BIAS = SENSOR_STATE_LAYOUT["accel_bias"]
SS_GYRO_BIAS = SENSOR_STATE_LAYOUT["gyro_bias"]
SS_MAG_NED = SENSOR_STATE_LAYOUT["mag_ned"]
SS_SIGMA = SENSOR_STATE_LAYOUT["sigma"]
SS_ORIGIN = SENSOR_STATE_LAYOUT["origin"]
SS_NOISE_POS = SENSOR_STATE_LAYOUT["noise_pos"]
SS_GPS_BIAS = SENSOR_STATE_LAYOUT["gps_bias"]
SS_BARO_BIAS = SENSOR_STATE_LAYOUT["baro_bias"]
SS_MAG_BIAS = SENSOR_STATE_LAYOUT["mag_bias"]
SS_GM = SENSOR_STATE_LAYOUT["gm"]
SS_FAILURE = SENSOR_STATE_LAYOUT["failure"]
SS_IMU_T = SENSOR_STATE_LAYOUT["imu_t"]
SS_IMU_VEL = SENSOR_STATE_LAYOUT["imu_vel"]
SS_FAILURE_COUNT = SENSOR_STATE_LAYOUT["failure_count"]
SS_FAILURE_RNG = SENSOR_STATE_LAYOUT["failure_rng"]
SS_FAILURE_RING = SENSOR_STATE_LAYOUT["failure_ring"]
# sensor failure injection (SS_FAILURE + index; values are MAVLink FAILURE_TYPE)
FAILURE_SENSORS = ("gyro", "accel", "mag", "baro", "gps")
F_GYRO, F_ACCEL, F_MAG, F_BARO, F_GPS = range(5)
FAILURE_TYPES = ("ok", "off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
SS_SIZE = SENSOR_STATE_LAYOUT.size
IMU, MAG, BARO, GPS, BATTERY = 0, 1, 2, 3, 4
NOISE_PER_SAMPLE = 25  # most standard normals one sample can use (6 + 3+3 + 1+1 + 6+3 + 2)
NOISE_BLOCK = 4096  # standard normals drawn from the Generator at a time


@dataclass(frozen=True)
class SensorParams:
    """Sensor rates, noise and bias levels, and the GPS status the receiver reports."""

    imu_rate_hz: int = 250  # [Hz] accelerometer + gyro (PX4 IMU_INTEG_RATE 250)
    mag_rate_hz: int = 100  # [Hz]
    baro_rate_hz: int = 50  # [Hz]
    gps_rate_hz: int = 10  # [Hz]
    battery_rate_hz: int = 10  # [Hz] battery monitor (voltage, current, coulomb counter)
    accel_noise_m_s2: float = 0.05  # [m/s^2] white-noise std dev per reading, each axis
    gyro_noise_rad_s: float = 0.005  # [rad/s] white-noise std dev per reading, each axis
    accel_bias_std_m_s2: float = 0.02  # [m/s^2] std dev of the constant per-run bias, each axis
    gyro_bias_std_rad_s: float = 0.001  # [rad/s] std dev of the constant per-run bias, each axis
    mag_noise_gauss: float = 0.005  # [gauss] white-noise std dev per reading, each axis
    mag_bias_gauss: float = 0.002  # [gauss] Gauss-Markov bias stationary std dev, each axis
    mag_bias_tau_s: float = 600.0  # [s] its correlation time (gazebo_magnetometer_plugin: 600 s)
    baro_noise_pa: float = 3.0  # [Pa] white-noise std dev per reading (~0.25 m)
    baro_bias_pa: float = 6.0  # [Pa] Gauss-Markov bias stationary std dev (~0.5 m)
    baro_bias_tau_s: float = 120.0  # [s] its correlation time (estimate: weather and thermal drift)
    gps_horizontal_noise_m: float = 0.02  # [m] white position noise std dev, north and east each
    gps_vertical_noise_m: float = 0.04  # [m] white position noise std dev, down
    gps_horizontal_bias_m: float = 0.4  # [m] Gauss-Markov position bias stationary std dev, N and E
    gps_vertical_bias_m: float = 0.6  # [m] the same, down
    gps_bias_tau_s: float = 60.0  # [s] its correlation time (gazebo_gps_plugin gps_corellation_time)
    gps_velocity_noise_m_s: float = 0.05  # [m/s] velocity noise std dev, each NED axis
    gps_eph_m: float = 0.8  # [m] reported horizontal accuracy (HIL_GPS eph, which PX4 reads as cm)
    gps_epv_m: float = 1.2  # [m] reported vertical accuracy (HIL_GPS epv)
    gps_satellites: int = 10  # [-] satellites visible
    gps_fix_type: int = 3  # [-] GPS_FIX_TYPE (3 = 3D fix)
    battery_voltage_noise_v: float = 0.01  # [V] pack voltage noise std dev
    battery_current_noise_a: float = 0.05  # [A] pack current noise std dev

    def __post_init__(self) -> None:
        errors: list[str] = []
        for row in sensor_rows():
            check_value(row, getattr(self, row.path), f"sensors.{row.path}", errors.append)
        if errors:
            raise ValueError("; ".join(errors))

    @classmethod
    def from_dict(cls, d: dict) -> SensorParams:
        """Build from a (possibly partial) dict; missing keys take defaults, unknown keys raise."""
        known = {f.name for f in fields(cls)}
        for key in d:
            if key not in known:
                raise ValueError(f"unknown sensor parameter {key!r} (known: {', '.join(sorted(known))})")
        return cls(**d)


# unit of a SensorParams field from its name's suffix (longest first)
_UNIT_SUFFIXES = (
    ("_rate_hz", "Hz"),
    ("_tau_s", "s"),
    ("_m_s2", "m/s^2"),
    ("_rad_s", "rad/s"),
    ("_m_s", "m/s"),
    ("_gauss", "gauss"),
    ("_pa", "Pa"),
    ("_m", "m"),
    ("_v", "V"),
    ("_a", "A"),
)
_COUNT_LIMITS = {"gps_fix_type": 8, "gps_satellites": 255}  # GPS_FIX_TYPE 0..8, a uint8 count


def sensor_rows() -> tuple[FieldSpec, ...]:
    """The validation rows (``common.schema``) of every :class:`SensorParams` field: rates
    1..1000000 Hz (a period of at least 1 µs), counts in their wire range, levels >= 0; the
    scenario's ``[sensors]`` table is checked against them at load."""
    rows = []
    for f in fields(SensorParams):
        unit = next((u for suffix, u in _UNIT_SUFFIXES if f.name.endswith(suffix)), "")
        if f.name.endswith("_rate_hz"):
            rng, kind = Range(1, _MAX_RATE_HZ), "int"
        elif f.name in _COUNT_LIMITS:
            rng, kind = Range(0, _COUNT_LIMITS[f.name]), "int"
        elif f.name.endswith("_tau_s"):  # a Gauss-Markov correlation time
            rng, kind = Range(0.0, lo_open=True), "float"
        else:
            rng, kind = Range(0.0), "float"
        rows.append(FieldSpec(f.name, kind, None, rng, unit=unit, description=f"sensor {f.name}"))
    return tuple(rows)


@dataclass(slots=True)
class SensorSample:
    """What the sensors report at ``time_us`` (SI). Arrays are shared between samples: read-only.

    Values of a sensor whose ``*_new`` flag is False are held from its previous reading.
    The ``truth_*`` fields are noise-free ground truth for HIL_STATE_QUATERNION only.
    The arrays are views of one buffer owned by this sample (safe to keep; do not write them).
    """

    time_us: int  # [µs]
    accel_gyro_new: bool
    mag_new: bool
    baro_new: bool
    gps_new: bool
    battery_new: bool
    accel_frd_m_s2: np.ndarray  # [m/s^2, FRD] specific force (about (0, 0, -9.81) at rest, level)
    gyro_frd_rad_s: np.ndarray  # [rad/s, FRD]
    mag_frd_gauss: np.ndarray  # [gauss, FRD]
    pressure_pa: float  # [Pa] static pressure
    temperature_c: float  # [degC] air temperature at the baro
    pressure_alt_m: float  # [m AMSL] ISA pressure altitude of the measured pressure
    gps_lat_deg: float  # [deg]
    gps_lon_deg: float  # [deg]
    gps_alt_m: float  # [m AMSL]
    gps_vel_ned_m_s: np.ndarray  # [m/s, NED]
    gps_ground_speed_m_s: float  # [m/s] horizontal speed
    gps_cog_deg: float  # [deg] course over ground 0..360, from the measured velocity
    gps_eph_m: float  # [m] reported horizontal accuracy
    gps_epv_m: float  # [m] reported vertical accuracy
    gps_satellites: int  # [-]
    gps_fix_type: int  # [-] GPS_FIX_TYPE
    battery_voltage_v: float  # [V] measured pack voltage
    battery_current_a: float  # [A] measured pack current, discharge positive
    battery_consumed_mah: float  # [mAh] coulomb counter of the measured current
    battery_energy_consumed_j: float  # [J] integral of measured voltage x measured current
    battery_remaining_pct: float  # [%] 100 (1 - consumed / capacity), clamped 0..100; NaN if unknown
    battery_cells: int  # [-] cells in series
    battery_temperature_c: float  # [degC]
    battery_cut_off: bool  # the pack's protection reports itself open
    truth_quaternion_wxyz: np.ndarray  # [-] body FRD -> NED
    truth_rates_frd_rad_s: np.ndarray  # [rad/s, FRD]
    truth_lat_deg: float  # [deg]
    truth_lon_deg: float  # [deg]
    truth_alt_m: float  # [m AMSL]
    truth_vel_ned_m_s: np.ndarray  # [m/s, NED]
    truth_accel_frd_m_s2: np.ndarray  # [m/s^2, FRD] noise-free specific force (what an ideal IMU reads)
    truth_true_airspeed_m_s: float  # [m/s] |velocity - wind|
    truth_ind_airspeed_m_s: float  # [m/s] TAS sqrt(rho / rho0)
    battery_failed_cell: int = 0  # [-] 1..n_s: a failed cell (vehicle/power_failures.py); 0 = none
    battery_failed_cell_voltage_v: float = 0.0  # [V] its measured voltage


def gauss_markov_factors(p: SensorParams) -> tuple[float, ...]:
    """Per-reading factors (phi, q) of the GPS, baro and magnetometer Gauss-Markov biases.

    ``phi = exp(-T / tau)`` and ``q = sigma sqrt(1 - phi^2)`` for the sensor period T [s], so that
    ``b <- phi b + q w`` (w standard normal) has the stationary std dev sigma: (phi gps, q gps
    horizontal [m], q gps vertical [m], phi baro, q baro [Pa], phi mag, q mag [gauss]).
    """
    out: list[float] = []
    for rate, tau, sigmas in (
        (p.gps_rate_hz, p.gps_bias_tau_s, (p.gps_horizontal_bias_m, p.gps_vertical_bias_m)),
        (p.baro_rate_hz, p.baro_bias_tau_s, (p.baro_bias_pa,)),
        (p.mag_rate_hz, p.mag_bias_tau_s, (p.mag_bias_gauss,)),
    ):
        period_s = (1_000_000 // rate) * 1e-6
        phi = math.exp(-period_s / tau)
        out.append(phi)
        out.extend(sigma * math.sqrt(1.0 - phi * phi) for sigma in sigmas)
    return tuple(out)


@njit
def _lcg(ss: np.ndarray) -> float:
    """The next uniform [0, 1) of the failure generator: a stream of its own, so the noise draws of
    the healthy sensors are unchanged by a failure."""
    s = (LCG_A * ss[SS_FAILURE_RNG] + LCG_C) % LCG_M
    ss[SS_FAILURE_RNG] = s
    return s / LCG_M


@njit
def _fresh(ss: np.ndarray, f: int) -> bool:
    """Whether failure slot ``f`` takes a fresh reading at this due time (False: the last is held)."""
    mode = ss[SS_FAILURE + f]
    if mode == FAILURE_OK:
        return True
    c = ss[SS_FAILURE_COUNT + f]
    ss[SS_FAILURE_COUNT + f] = c + 1.0
    if mode == FAILURE_STUCK:
        return False
    if mode == FAILURE_SLOW:
        return c % SLOW_FACTOR == 0.0
    if mode == FAILURE_INTERMITTENT:
        return _lcg(ss) >= INTERMITTENT_DROP
    return True  # off (not reported), garbage, wrong, delayed: from a fresh reading


@njit
def _corrupt(
    ss: np.ndarray, f: int, sv: np.ndarray, base: int, n: int, lo: float, hi: float, wrong: float
) -> None:
    """Garbage (uniform lo..hi), wrong (+ ``wrong`` on each) or delayed (DELAY_SAMPLES readings old)
    in place of the fresh readings ``sv[base:base + n]`` of failure slot ``f``."""
    mode = ss[SS_FAILURE + f]
    if mode == FAILURE_GARBAGE:
        for i in range(n):
            sv[base + i] = lo + (hi - lo) * _lcg(ss)
    elif mode == FAILURE_WRONG:
        for i in range(n):
            sv[base + i] += wrong
    elif mode == FAILURE_DELAYED:
        ring = SS_FAILURE_RING + f * DELAY_SAMPLES * 6
        c = int(ss[SS_FAILURE_COUNT + f]) - 1  # this reading's number since the failure began
        if c == 0:  # the history starts at the injection: the first readings repeat it
            for s in range(DELAY_SAMPLES):
                for i in range(n):
                    ss[ring + s * 6 + i] = sv[base + i]
        slot = ring + (c % DELAY_SAMPLES) * 6
        for i in range(n):  # the reading of DELAY_SAMPLES due times ago out, this one in
            old = ss[slot + i]
            ss[slot + i] = sv[base + i]
            sv[base + i] = old


@njit
def sense(t_us: int, tv: np.ndarray, ss: np.ndarray, sv: np.ndarray, noise: np.ndarray) -> int:
    """The sensor model: readings at ``t_us`` [µs] from the truth vector ``tv`` (``TV_*``, SI) into ``sv``.

    ``sv`` (``SV_*``) holds the previous readings; the sensors that are due (a new multiple of their
    period) get new values, the others keep theirs, and the ``*_NEW`` flags say which. ``ss``
    (``SS_*``) is the suite's state (periods, biases, noise levels, counters, origin); white noise is
    read in order from the pre-drawn block of standard normals ``noise`` from ``ss[SS_NOISE_POS]``
    (at most ``NOISE_PER_SAMPLE`` per call: the caller refills the block). Returns 0, or 1 (nothing
    changed) when ``t_us`` is before the previous sample.
    """
    if ss[SS_LAST_T] >= 0.0 and t_us < ss[SS_LAST_T]:
        return 1
    ss[SS_LAST_T] = t_us
    j = int(ss[SS_NOISE_POS])

    # rotation body -> NED from the quaternion; columns of R are the body axes in NED
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_elements(
        tv[TV_QUAT], tv[TV_QUAT + 1], tv[TV_QUAT + 2], tv[TV_QUAT + 3]
    )

    # specific force f = a - g in NED, then R^T f in FRD
    an, ae = tv[TV_ACC], tv[TV_ACC + 1]
    ad = tv[TV_ACC + 2] - STANDARD_GRAVITY
    fx = r00 * an + r10 * ae + r20 * ad
    fy = r01 * an + r11 * ae + r21 * ad
    fz = r02 * an + r12 * ae + r22 * ad

    k = t_us // int(ss[SS_PERIOD + IMU])
    new = k != ss[SS_K + IMU]
    sv[SV_ACCEL_GYRO_NEW] = 1.0 if new else 0.0
    if new:
        ss[SS_K + IMU] = k
        sa, sg = ss[SS_SIGMA], ss[SS_SIGMA + 1]
        # the accelerometer reads the mean specific force since its last reading (an integrating
        # IMU, as PX4's delta velocities): a velocity step (touchdown) is one period's mean, not the
        # last physics step's acceleration held for a whole IMU period
        fax, fay, faz = fx, fy, fz
        dt_imu = (t_us - ss[SS_IMU_T]) * 1e-6
        if ss[SS_IMU_T] >= 0.0 and dt_imu > 0.0:
            an = (tv[TV_VEL] - ss[SS_IMU_VEL]) / dt_imu
            ae = (tv[TV_VEL + 1] - ss[SS_IMU_VEL + 1]) / dt_imu
            ad = (tv[TV_VEL + 2] - ss[SS_IMU_VEL + 2]) / dt_imu - STANDARD_GRAVITY
            fax = r00 * an + r10 * ae + r20 * ad
            fay = r01 * an + r11 * ae + r21 * ad
            faz = r02 * an + r12 * ae + r22 * ad
        ss[SS_IMU_T] = t_us
        for i in range(3):
            ss[SS_IMU_VEL + i] = tv[TV_VEL + i]
        # stuck, slow, intermittent: the last reading again (the IMU paces the lockstep: always new)
        if _fresh(ss, F_ACCEL):
            sv[SV_ACCEL] = fax + ss[SS_ACCEL_BIAS] + sa * noise[j]
            sv[SV_ACCEL + 1] = fay + ss[SS_ACCEL_BIAS + 1] + sa * noise[j + 1]
            sv[SV_ACCEL + 2] = faz + ss[SS_ACCEL_BIAS + 2] + sa * noise[j + 2]
            if ss[SS_FAILURE + F_ACCEL] != FAILURE_OK:
                g = GARBAGE_ACCEL_M_S2
                _corrupt(ss, F_ACCEL, sv, SV_ACCEL, 3, -g, g, WRONG_ACCEL_M_S2)
        if _fresh(ss, F_GYRO):
            for i in range(3):
                sv[SV_GYRO + i] = tv[TV_OMEGA + i] + ss[SS_GYRO_BIAS + i] + sg * noise[j + 3 + i]
            if ss[SS_FAILURE + F_GYRO] != FAILURE_OK:
                g = GARBAGE_GYRO_RAD_S
                _corrupt(ss, F_GYRO, sv, SV_GYRO, 3, -g, g, WRONG_GYRO_RAD_S)
        j += 6

    k = t_us // int(ss[SS_PERIOD + MAG])
    new = k != ss[SS_K + MAG]
    sv[SV_MAG_NEW] = 1.0 if new else 0.0
    if new:
        ss[SS_K + MAG] = k
        bn, be, bd = ss[SS_MAG_NED], ss[SS_MAG_NED + 1], ss[SS_MAG_NED + 2]
        sm = ss[SS_SIGMA + 2]
        phi, q = ss[SS_GM + 5], ss[SS_GM + 6]
        for i in range(3):
            ss[SS_MAG_BIAS + i] = phi * ss[SS_MAG_BIAS + i] + q * noise[j + 3 + i]
        fm = ss[SS_FAILURE + F_MAG]
        if _fresh(ss, F_MAG):
            if fm != FAILURE_OFF:
                sv[SV_MAG] = (r00 * bn + r10 * be + r20 * bd) + ss[SS_MAG_BIAS] + sm * noise[j]
                sv[SV_MAG + 1] = (r01 * bn + r11 * be + r21 * bd) + ss[SS_MAG_BIAS + 1] + sm * noise[j + 1]
                sv[SV_MAG + 2] = (r02 * bn + r12 * be + r22 * bd) + ss[SS_MAG_BIAS + 2] + sm * noise[j + 2]
            if fm == FAILURE_WRONG:  # rotated 90 deg about the body z axis
                mx = sv[SV_MAG]
                sv[SV_MAG] = -sv[SV_MAG + 1]
                sv[SV_MAG + 1] = mx
            elif fm != FAILURE_OK and fm != FAILURE_OFF:
                _corrupt(ss, F_MAG, sv, SV_MAG, 3, -GARBAGE_MAG_GAUSS, GARBAGE_MAG_GAUSS, 0.0)
        elif fm != FAILURE_STUCK:  # slow, intermittent: no reading this time
            sv[SV_MAG_NEW] = 0.0
        if fm == FAILURE_OFF:
            sv[SV_MAG_NEW] = 0.0
        j += 6

    alt0 = ss[SS_ORIGIN + 2]
    k = t_us // int(ss[SS_PERIOD + BARO])
    new = k != ss[SS_K + BARO]
    sv[SV_BARO_NEW] = 1.0 if new else 0.0
    if new:
        ss[SS_K + BARO] = k
        alt = alt0 - tv[TV_POS + 2]
        ss[SS_BARO_BIAS] = ss[SS_GM + 3] * ss[SS_BARO_BIAS] + ss[SS_GM + 4] * noise[j + 1]
        pressure = isa_pressure_pa(alt) + ss[SS_BARO_BIAS] + ss[SS_SIGMA + 3] * noise[j]
        j += 2
        fb = ss[SS_FAILURE + F_BARO]
        if _fresh(ss, F_BARO):
            if fb == FAILURE_GARBAGE:
                lo, hi = GARBAGE_PRESSURE_PA
                pressure = lo + (hi - lo) * _lcg(ss)
            elif fb == FAILURE_WRONG:
                pressure += WRONG_BARO_PA
            if fb != FAILURE_OFF:
                sv[SV_PRESSURE] = pressure
                sv[SV_TEMPERATURE] = isa_temperature_k(alt) - _KELVIN_OFFSET
                sv[SV_PRESSURE_ALT] = isa_pressure_altitude_m(pressure)
            if fb == FAILURE_DELAYED:
                _corrupt(ss, F_BARO, sv, SV_PRESSURE, 3, 0.0, 0.0, 0.0)
        elif fb != FAILURE_STUCK:
            sv[SV_BARO_NEW] = 0.0
        if fb == FAILURE_OFF:
            sv[SV_BARO_NEW] = 0.0

    lat0, lon0, m_n, m_e = ss[SS_ORIGIN], ss[SS_ORIGIN + 1], ss[SS_ORIGIN + 3], ss[SS_ORIGIN + 4]
    k = t_us // int(ss[SS_PERIOD + GPS])
    new = k != ss[SS_K + GPS]
    sv[SV_GPS_NEW] = 1.0 if new else 0.0
    if new:
        ss[SS_K + GPS] = k
        h, v, sgv = ss[SS_SIGMA + 4], ss[SS_SIGMA + 5], ss[SS_SIGMA + 6]
        phi = ss[SS_GM]
        ss[SS_GPS_BIAS] = phi * ss[SS_GPS_BIAS] + ss[SS_GM + 1] * noise[j + 6]
        ss[SS_GPS_BIAS + 1] = phi * ss[SS_GPS_BIAS + 1] + ss[SS_GM + 1] * noise[j + 7]
        ss[SS_GPS_BIAS + 2] = phi * ss[SS_GPS_BIAS + 2] + ss[SS_GM + 2] * noise[j + 8]
        lat, lon, alt = ned_to_geodetic_deg(
            tv[TV_POS] + ss[SS_GPS_BIAS] + h * noise[j],
            tv[TV_POS + 1] + ss[SS_GPS_BIAS + 1] + h * noise[j + 1],
            tv[TV_POS + 2] + ss[SS_GPS_BIAS + 2] + v * noise[j + 2],
            lat0,
            lon0,
            alt0,
            m_n,
            m_e,
        )
        fg = ss[SS_FAILURE + F_GPS]
        if _fresh(ss, F_GPS):
            if fg != FAILURE_OFF:
                sv[SV_GPS_LAT], sv[SV_GPS_LON], sv[SV_GPS_ALT] = lat, lon, alt
                for i in range(3):
                    sv[SV_GPS_VEL + i] = tv[TV_VEL + i] + sgv * noise[j + 3 + i]
            if fg == FAILURE_GARBAGE:  # anywhere on Earth, at any speed
                sv[SV_GPS_LAT] = -90.0 + 180.0 * _lcg(ss)
                sv[SV_GPS_LON] = -180.0 + 360.0 * _lcg(ss)
                sv[SV_GPS_ALT] = -500.0 + 9500.0 * _lcg(ss)
                for i in range(3):
                    sv[SV_GPS_VEL + i] = -50.0 + 100.0 * _lcg(ss)
            elif fg == FAILURE_WRONG:
                sv[SV_GPS_LAT] += WRONG_GPS_DEG
                sv[SV_GPS_LON] += WRONG_GPS_DEG
                sv[SV_GPS_ALT] += WRONG_GPS_ALT_M
                for i in range(3):
                    sv[SV_GPS_VEL + i] += WRONG_GPS_VEL[i]
            elif fg == FAILURE_DELAYED:
                _corrupt(ss, F_GPS, sv, SV_GPS_LAT, 6, 0.0, 0.0, 0.0)
        elif fg != FAILURE_STUCK:
            sv[SV_GPS_NEW] = 0.0
        if fg == FAILURE_OFF:  # the receiver silent: no HIL_GPS
            sv[SV_GPS_NEW] = 0.0
        j += 9
        vn, ve = sv[SV_GPS_VEL], sv[SV_GPS_VEL + 1]
        sv[SV_GPS_SPEED] = math.hypot(vn, ve)
        sv[SV_GPS_COG] = math.degrees(math.atan2(ve, vn)) % 360.0

    k = t_us // int(ss[SS_PERIOD + BATTERY])
    new = k != ss[SS_K + BATTERY]
    sv[SV_BATTERY_NEW] = 1.0 if new else 0.0
    if new:
        ss[SS_K + BATTERY] = k
        bat_v = tv[TV_VBAT] + ss[SS_SIGMA + 7] * noise[j]
        bat_i = tv[TV_IBAT] + ss[SS_SIGMA + 8] * noise[j + 1]
        j += 2
        sv[SV_BAT_V], sv[SV_BAT_I] = bat_v, bat_i
        # the failed cell's tap: the pack's measurement noise shared over the cells (no extra draw)
        cells = tv[TV_CELLS] if tv[TV_CELLS] > 0.0 else 1.0
        sv[SV_BAT_FAILED_CELL_V] = tv[TV_FAILED_CELL_V] + ss[SS_SIGMA + 7] * noise[j - 2] / cells
        if ss[SS_LAST_BAT_T] >= 0.0:
            dt = (t_us - int(ss[SS_LAST_BAT_T])) * 1e-6
            ss[SS_BAT_CONSUMED_C] += bat_i * dt
            ss[SS_BAT_ENERGY_J] += bat_v * bat_i * dt
        ss[SS_LAST_BAT_T] = t_us
        cap = tv[TV_CAP]
        if cap > 0.0:
            sv[SV_BAT_REMAINING] = min(100.0, max(0.0, 100.0 * (1.0 - ss[SS_BAT_CONSUMED_C] / cap)))
        else:
            sv[SV_BAT_REMAINING] = math.nan
    sv[SV_BAT_CONSUMED_MAH] = ss[SS_BAT_CONSUMED_C] / 3.6
    sv[SV_BAT_ENERGY_J] = ss[SS_BAT_ENERGY_J]
    ss[SS_NOISE_POS] = j

    # noise-free truth for HIL_STATE_QUATERNION
    for i in range(4):
        sv[SV_TRUTH_QUAT + i] = tv[TV_QUAT + i]
    for i in range(3):
        sv[SV_TRUTH_RATES + i] = tv[TV_OMEGA + i]
        sv[SV_TRUTH_VEL + i] = tv[TV_VEL + i]
    lat, lon, alt = ned_to_geodetic_deg(
        tv[TV_POS], tv[TV_POS + 1], tv[TV_POS + 2], lat0, lon0, alt0, m_n, m_e
    )
    sv[SV_TRUTH_LAT], sv[SV_TRUTH_LON], sv[SV_TRUTH_ALT] = lat, lon, alt
    sv[SV_TRUTH_ACCEL], sv[SV_TRUTH_ACCEL + 1], sv[SV_TRUTH_ACCEL + 2] = fx, fy, fz
    wn, we, wd = tv[TV_WIND], tv[TV_WIND + 1], tv[TV_WIND + 2]
    vn_t, ve_t, vd_t = tv[TV_VEL], tv[TV_VEL + 1], tv[TV_VEL + 2]
    tas = math.sqrt((vn_t - wn) ** 2 + (ve_t - we) ** 2 + (vd_t - wd) ** 2)
    sv[SV_TRUTH_TAS] = tas
    sv[SV_TRUTH_IAS] = tas * math.sqrt(isa_density_kg_m3(alt) / ISA_RHO0_KG_M3)
    return 0


@njit
def truth_vector(x: np.ndarray, aux: np.ndarray, p: np.ndarray, tv: np.ndarray) -> None:
    """Fill the truth vector ``tv`` (``TV_*``) from the kernel arrays (``vehicle.layout``).

    The same quantities as ``Simulation.truth()`` (GroundTruth), without building a snapshot.
    """
    for i in range(3):
        tv[TV_POS + i] = x[X_POS + i]
        tv[TV_VEL + i] = x[X_VEL + i]
        tv[TV_ACC + i] = aux[A_ACC + i]
        tv[TV_OMEGA + i] = x[X_OMEGA + i]
        tv[TV_WIND + i] = p[P_WIND + i]
    for i in range(4):
        tv[TV_QUAT + i] = x[X_QUAT + i]
    tv[TV_VBAT] = aux[A_VBUS]
    tv[TV_IBAT] = aux[A_IBAT]
    tv[TV_CAP] = p[P_BAT_CAP]
    tv[TV_CELLS] = p[P_BAT_NS]
    tv[TV_TEMP] = p[P_T_AMB] - KELVIN_OFFSET + x[X_DT_BAT]  # the pack node (powertrain/thermal.py)
    tv[TV_CUT] = 1.0 if aux[A_CUT] > 0.5 else 0.0
    tv[TV_FAILED_CELL] = p[P_FCELL]
    tv[TV_FAILED_CELL_V] = aux[A_FCELL_V]


@njit
def sense_state(
    t_us: int,
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    tv: np.ndarray,
    ss: np.ndarray,
    sv: np.ndarray,
    noise: np.ndarray,
) -> int:
    """:func:`truth_vector` then :func:`sense` at ``t_us`` [µs], in one compiled call."""
    truth_vector(x, aux, p, tv)
    return sense(t_us, tv, ss, sv, noise)


class SensorSuite:
    """All sensors of one vehicle; call :meth:`sample` with monotonically non-decreasing times.

    The model is the compiled :func:`sense` over flat arrays: ``state`` (``SS_*``), ``values`` (the
    current readings, ``SV_*``) and a block of standard normals pre-drawn from the suite's Generator
    (consumed in the same order as drawing them one reading at a time would).
    """

    def __init__(
        self,
        params: SensorParams,
        origin: GeodeticOrigin,
        rng: np.random.Generator,
        mag_field: MagneticField | None = None,
    ) -> None:
        self.params = params
        self.origin = origin
        self._rng = rng
        # default: the World Magnetic Model at home, as PX4 looks it up (vehicle.geomag)
        field_model = px4_wmm_field(origin.lat_deg, origin.lon_deg) if mag_field is None else mag_field
        mag_ned = magnetic_field_ned_gauss(origin.lat_deg, origin.lon_deg, field_model)
        # constant per-run biases (drawn once, in this order)
        self.accel_bias_frd_m_s2 = rng.normal(0.0, params.accel_bias_std_m_s2, 3)
        self.gyro_bias_frd_rad_s = rng.normal(0.0, params.gyro_bias_std_rad_s, 3)
        ss = np.zeros(SS_SIZE)
        ss[SS_K : SS_K + 5] = -1.0
        ss[SS_FAILURE_RNG] = LCG_SEED
        p = params
        rates = (p.imu_rate_hz, p.mag_rate_hz, p.baro_rate_hz, p.gps_rate_hz, p.battery_rate_hz)
        ss[SS_PERIOD : SS_PERIOD + 5] = [1_000_000 // r for r in rates]
        ss[SS_LAST_T] = ss[SS_LAST_BAT_T] = ss[SS_IMU_T] = -1.0
        ss[SS_ACCEL_BIAS : SS_ACCEL_BIAS + 3] = self.accel_bias_frd_m_s2
        ss[SS_GYRO_BIAS : SS_GYRO_BIAS + 3] = self.gyro_bias_frd_rad_s
        ss[SS_MAG_NED : SS_MAG_NED + 3] = mag_ned
        ss[SS_SIGMA : SS_SIGMA + 9] = (
            p.accel_noise_m_s2,
            p.gyro_noise_rad_s,
            p.mag_noise_gauss,
            p.baro_noise_pa,
            p.gps_horizontal_noise_m,
            p.gps_vertical_noise_m,
            p.gps_velocity_noise_m_s,
            p.battery_voltage_noise_v,
            p.battery_current_noise_a,
        )
        ss[SS_GM : SS_GM + 7] = gauss_markov_factors(p)
        ss[SS_ORIGIN : SS_ORIGIN + 5] = (
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
            *origin.radii_m_per_rad,
        )
        self.state = ss
        self.values = np.full(SV_SIZE, math.nan)
        self.values[SV_BAT_CONSUMED_MAH] = self.values[SV_BAT_ENERGY_J] = 0.0
        self.noise = np.zeros(0)
        self.truth_values = np.zeros(TV_SIZE)  # the truth vector (TV_*) the model reads

    @property
    def consumed_charge_c(self) -> float:
        """[C] the battery monitor's coulomb counter."""
        return float(self.state[SS_BAT_CONSUMED_C])

    @consumed_charge_c.setter
    def consumed_charge_c(self, value_c: float) -> None:
        self.state[SS_BAT_CONSUMED_C] = value_c

    def ensure_noise(self, n: int = NOISE_PER_SAMPLE) -> np.ndarray:
        """Make at least ``n`` unused standard normals available in :attr:`noise`; returns the block."""
        pos = int(self.state[SS_NOISE_POS])
        if self.noise.shape[0] - pos < n:
            fresh = self._rng.standard_normal(max(NOISE_BLOCK, n))
            self.noise = np.concatenate((self.noise[pos:], fresh))
            self.state[SS_NOISE_POS] = 0.0
        return self.noise

    def sample(self, truth: GroundTruth) -> SensorSample:
        """Readings at ``truth.time_us`` [µs]: new ones for the sensors that are due, others held."""
        tv = self.truth_values
        tv[TV_POS : TV_POS + 3] = truth.position_ned_m
        tv[TV_VEL : TV_VEL + 3] = truth.velocity_ned_m_s
        tv[TV_ACC : TV_ACC + 3] = truth.acceleration_ned_m_s2
        tv[TV_QUAT : TV_QUAT + 4] = truth.quaternion_wxyz
        tv[TV_OMEGA : TV_OMEGA + 3] = truth.angular_velocity_frd_rad_s
        tv[TV_WIND : TV_WIND + 3] = truth.wind_ned_m_s
        tv[TV_VBAT] = truth.battery_voltage_v
        tv[TV_IBAT] = truth.battery_current_a
        tv[TV_CAP] = truth.battery_capacity_c
        tv[TV_CELLS] = truth.battery_cells_series
        tv[TV_TEMP] = truth.battery_temperature_c
        tv[TV_CUT] = 1.0 if truth.battery_cut_off else 0.0
        tv[TV_FAILED_CELL] = truth.battery_failed_cell
        tv[TV_FAILED_CELL_V] = truth.battery_failed_cell_voltage_v
        t = int(truth.time_us)
        if sense(t, tv, self.state, self.values, self.ensure_noise()):
            self._backwards(t)
        return self.current_sample(t)

    def sample_state(self, t_us: int, x: np.ndarray, aux: np.ndarray, p: np.ndarray) -> SensorSample:
        """Readings at ``t_us`` [µs] straight from the kernel arrays (no GroundTruth snapshot)."""
        if sense_state(t_us, x, aux, p, self.truth_values, self.state, self.values, self.ensure_noise()):
            self._backwards(t_us)
        return self.current_sample(t_us)

    def _backwards(self, t_us: int) -> None:
        last = int(self.state[SS_LAST_T])
        raise ValueError(f"sensor time went backwards: {t_us} µs after {last} µs")

    def current_sample(self, t_us: int) -> SensorSample:
        """The SensorSample of the last :func:`sense` call (taken at ``t_us`` [µs]), on its own buffer."""
        v = self.values.copy()
        f = v.tolist()
        tv = self.truth_values
        p = self.params
        return SensorSample(
            time_us=t_us,
            accel_gyro_new=f[SV_ACCEL_GYRO_NEW] > 0.5,
            mag_new=f[SV_MAG_NEW] > 0.5,
            baro_new=f[SV_BARO_NEW] > 0.5,
            gps_new=f[SV_GPS_NEW] > 0.5,
            battery_new=f[SV_BATTERY_NEW] > 0.5,
            accel_frd_m_s2=v[SV_ACCEL : SV_ACCEL + 3],
            gyro_frd_rad_s=v[SV_GYRO : SV_GYRO + 3],
            mag_frd_gauss=v[SV_MAG : SV_MAG + 3],
            pressure_pa=f[SV_PRESSURE],
            temperature_c=f[SV_TEMPERATURE],
            pressure_alt_m=f[SV_PRESSURE_ALT],
            gps_lat_deg=f[SV_GPS_LAT],
            gps_lon_deg=f[SV_GPS_LON],
            gps_alt_m=f[SV_GPS_ALT],
            gps_vel_ned_m_s=v[SV_GPS_VEL : SV_GPS_VEL + 3],
            gps_ground_speed_m_s=f[SV_GPS_SPEED],
            gps_cog_deg=f[SV_GPS_COG],
            gps_eph_m=p.gps_eph_m,
            gps_epv_m=p.gps_epv_m,
            gps_satellites=p.gps_satellites,
            gps_fix_type=p.gps_fix_type,
            battery_voltage_v=f[SV_BAT_V],
            battery_current_a=f[SV_BAT_I],
            battery_consumed_mah=f[SV_BAT_CONSUMED_MAH],
            battery_energy_consumed_j=f[SV_BAT_ENERGY_J],
            battery_remaining_pct=f[SV_BAT_REMAINING],
            battery_cells=int(tv[TV_CELLS]),
            battery_temperature_c=float(tv[TV_TEMP]),
            battery_cut_off=bool(tv[TV_CUT] > 0.5),
            battery_failed_cell=int(tv[TV_FAILED_CELL]),
            battery_failed_cell_voltage_v=f[SV_BAT_FAILED_CELL_V],
            truth_quaternion_wxyz=v[SV_TRUTH_QUAT : SV_TRUTH_QUAT + 4],
            truth_rates_frd_rad_s=v[SV_TRUTH_RATES : SV_TRUTH_RATES + 3],
            truth_lat_deg=f[SV_TRUTH_LAT],
            truth_lon_deg=f[SV_TRUTH_LON],
            truth_alt_m=f[SV_TRUTH_ALT],
            truth_vel_ned_m_s=v[SV_TRUTH_VEL : SV_TRUTH_VEL + 3],
            truth_accel_frd_m_s2=v[SV_TRUTH_ACCEL : SV_TRUTH_ACCEL + 3],
            truth_true_airspeed_m_s=f[SV_TRUTH_TAS],
            truth_ind_airspeed_m_s=f[SV_TRUTH_IAS],
        )
