"""MAVLink message records with exactly MAVLink's field names and wire units, and their builders.

The records are plain ``slots`` dataclasses; ``bridges/mavlink/codec.py`` is the only place that turns
them into pymavlink messages. The ``build_*`` functions are the one place where a SensorSample (SI)
becomes wire units for these messages (mavlink common.xml):

- HIL_SENSOR: acc [m/s^2], gyro [rad/s], mag [gauss], abs/diff pressure [hPa], pressure_alt [m],
  temperature [degC]; ``fields_updated`` carries whole PX4 groups only for sensors with a new reading.
- HIL_GPS: lat/lon [degE7], alt [mm], eph/epv [cm] (PX4 reads them as cm of accuracy), vel/vn/ve/vd
  [cm/s], cog [cdeg] 0..35999 (65535 unknown), yaw [cdeg] (0 = not available).
- HIL_STATE_QUATERNION: lat/lon [degE7], alt [mm], vx/vy/vz [cm/s], airspeeds [cm/s], acc [mG].
- BATTERY_STATUS: voltages [mV] per cell (unused 65535), current [cA] (-1 unknown), consumed [mAh]
  (-1 unknown), energy [hJ] (-1 unknown), remaining [%] (-1 unknown), temperature [cdegC]
  (INT16_MAX unknown).

This module must not import ``vehicle`` (the embedded autopilot imports it); the builders take any
object with the attributes of ``vehicle.sensors.SensorSample``.

HIL_STATE_QUATERNION also has an array form (``HSQ_*`` indices into a float64 array, integers exactly
representable) for compiled callers: :func:`hil_state_quaternion_into` is the one conversion to wire
units (``build_hil_state_quaternion`` goes through it too), and :func:`hil_state_quaternion_record`
turns the array into the record. The embedded backend's compiled control ticks pass the array record
to the autopilot (``sitl/embedded.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.jit import njit
from common.layout import Layout

STANDARD_GRAVITY = 9.80665  # [m/s^2] for m/s^2 -> mG (duplicated from vehicle.world: layering)

# HIL_SENSOR_UPDATED_FLAGS groups as PX4's simulator_mavlink requires them (every bit of a group)
HIL_SENSOR_ACCEL = 0x7  # XACC | YACC | ZACC
HIL_SENSOR_GYRO = 0x38  # XGYRO | YGYRO | ZGYRO
HIL_SENSOR_MAG = 0x1C0  # XMAG | YMAG | ZMAG
HIL_SENSOR_BARO = 0x1A00  # ABS_PRESSURE | PRESSURE_ALT | TEMPERATURE
HIL_SENSOR_DIFF_PRESS = 0x400  # DIFF_PRESSURE
HIL_SENSOR_RESET = 0x80000000  # full reset of the simulated sensors
_ACCEL_GYRO = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO

UINT16_MAX = 65535
INT16_MAX = 32767
INT16_MIN = -32768
INT8_MAX = 127
INT32_MAX = 2147483647
INT32_MIN = -2147483648

GPS_COG_UNKNOWN = UINT16_MAX  # HIL_GPS cog when not known
BATTERY_VOLTAGES_LEN = 10  # BATTERY_STATUS.voltages: cells 1..10
BATTERY_VOLTAGES_EXT_LEN = 4  # BATTERY_STATUS.voltages_ext: cells 11..14 (unused = 0)

MAV_BATTERY_FUNCTION_ALL = 1
MAV_BATTERY_TYPE_LIPO = 1
MAV_BATTERY_CHARGE_STATE_OK = 1
MAV_BATTERY_CHARGE_STATE_LOW = 2
MAV_BATTERY_CHARGE_STATE_CRITICAL = 3
MAV_BATTERY_CHARGE_STATE_EMERGENCY = 4
MAV_BATTERY_CHARGE_STATE_FAILED = 5
MAV_BATTERY_MODE_UNKNOWN = 0
# charge-state thresholds on remaining [%], PX4's BAT_LOW_THR / BAT_CRIT_THR / BAT_EMERGEN_THR defaults
BATTERY_LOW_PCT = 15.0
BATTERY_CRITICAL_PCT = 7.0
BATTERY_EMERGENCY_PCT = 5.0


@dataclass(slots=True)
class HilSensor:
    """HIL_SENSOR (107)."""

    time_usec: int  # [us]
    xacc: float  # [m/s^2] FRD
    yacc: float
    zacc: float
    xgyro: float  # [rad/s] FRD
    ygyro: float
    zgyro: float
    xmag: float  # [gauss] FRD
    ymag: float
    zmag: float
    abs_pressure: float  # [hPa]
    diff_pressure: float  # [hPa]
    pressure_alt: float  # [m]
    temperature: float  # [degC]
    fields_updated: int  # HIL_SENSOR_UPDATED_FLAGS bitmask
    id: int = 0  # sensor instance; 0 advances PX4's lockstep


@dataclass(slots=True)
class HilGps:
    """HIL_GPS (113)."""

    time_usec: int  # [us]
    fix_type: int  # GPS_FIX_TYPE
    lat: int  # [degE7]
    lon: int  # [degE7]
    alt: int  # [mm] AMSL
    eph: int  # [cm] horizontal accuracy as PX4 reads it (uint16, 65535 unknown)
    epv: int  # [cm] vertical accuracy (uint16, 65535 unknown)
    vel: int  # [cm/s] ground speed (uint16, 65535 unknown)
    vn: int  # [cm/s] north (int16)
    ve: int  # [cm/s] east
    vd: int  # [cm/s] down
    cog: int  # [cdeg] 0..35999, 65535 unknown
    satellites_visible: int  # (uint8, 255 unknown)
    id: int = 0  # GPS instance
    yaw: int = 0  # [cdeg] 0 = not available, 36000 = north


@dataclass(slots=True)
class HilStateQuaternion:
    """HIL_STATE_QUATERNION (115): ground truth only (PX4 publishes it to *_groundtruth topics)."""

    time_usec: int  # [us]
    attitude_quaternion: list[float]  # [-] (w, x, y, z) body FRD -> NED
    rollspeed: float  # [rad/s]
    pitchspeed: float  # [rad/s]
    yawspeed: float  # [rad/s]
    lat: int  # [degE7]
    lon: int  # [degE7]
    alt: int  # [mm] AMSL
    vx: int  # [cm/s] north (int16)
    vy: int  # [cm/s] east
    vz: int  # [cm/s] down
    ind_airspeed: int  # [cm/s] (uint16)
    true_airspeed: int  # [cm/s] (uint16)
    xacc: int  # [mG] FRD specific force (int16)
    yacc: int  # [mG]
    zacc: int  # [mG]


@dataclass(slots=True)
class BatteryStatus:
    """BATTERY_STATUS (147)."""

    id: int
    battery_function: int  # MAV_BATTERY_FUNCTION
    type: int  # MAV_BATTERY_TYPE
    temperature: int  # [cdegC] (int16, INT16_MAX unknown)
    voltages: list[int]  # [mV] cells 1..10 (uint16, UINT16_MAX = no cell)
    current_battery: int  # [cA] (int16, -1 unknown)
    current_consumed: int  # [mAh] (int32, -1 unknown)
    energy_consumed: int  # [hJ] (int32, -1 unknown)
    battery_remaining: int  # [%] (int8, -1 unknown)
    time_remaining: int = 0  # [s] (int32, 0 = not provided)
    charge_state: int = 0  # MAV_BATTERY_CHARGE_STATE (0 undefined)
    voltages_ext: list[int] = field(default_factory=lambda: [0] * BATTERY_VOLTAGES_EXT_LEN)  # [mV] 11..14
    mode: int = MAV_BATTERY_MODE_UNKNOWN  # MAV_BATTERY_MODE
    fault_bitmask: int = 0  # MAV_BATTERY_FAULT


@dataclass(slots=True)
class HilActuatorControls:
    """HIL_ACTUATOR_CONTROLS (93), PX4 -> simulator."""

    time_usec: int  # [us]
    controls: list[float]  # [-] 16 outputs; motors 0..1, others -1..1; all 0 when disarmed
    mode: int  # MAV_MODE_FLAG bits (128 = armed)
    flags: int  # HIL_ACTUATOR_CONTROLS_FLAGS (1 = lockstep)


# HIL_STATE_QUATERNION as a float64 array (compiled callers): the fields of the record, in its order,
# in wire units
HSQ_LAYOUT = Layout(
    (
        ("time_usec", 1, "us"),
        ("attitude_quaternion", 4, "-"),
        ("rollspeed", 1, "rad/s"),
        ("pitchspeed", 1, "rad/s"),
        ("yawspeed", 1, "rad/s"),
        ("lat", 1, "degE7"),
        ("lon", 1, "degE7"),
        ("alt", 1, "mm"),
        ("vx", 1, "cm/s"),
        ("vy", 1, "cm/s"),
        ("vz", 1, "cm/s"),
        ("ind_airspeed", 1, "cm/s"),
        ("true_airspeed", 1, "cm/s"),
        ("xacc", 1, "mG"),
        ("yacc", 1, "mG"),
        ("zacc", 1, "mG"),
    )
)
HSQ_TIME_USEC = HSQ_LAYOUT["time_usec"]
HSQ_ATTITUDE_QUATERNION = HSQ_LAYOUT["attitude_quaternion"]
HSQ_ROLLSPEED = HSQ_LAYOUT["rollspeed"]
HSQ_PITCHSPEED = HSQ_LAYOUT["pitchspeed"]
HSQ_YAWSPEED = HSQ_LAYOUT["yawspeed"]
HSQ_LAT = HSQ_LAYOUT["lat"]
HSQ_LON = HSQ_LAYOUT["lon"]
HSQ_ALT = HSQ_LAYOUT["alt"]
HSQ_VX = HSQ_LAYOUT["vx"]
HSQ_VY = HSQ_LAYOUT["vy"]
HSQ_VZ = HSQ_LAYOUT["vz"]
HSQ_IND_AIRSPEED = HSQ_LAYOUT["ind_airspeed"]
HSQ_TRUE_AIRSPEED = HSQ_LAYOUT["true_airspeed"]
HSQ_XACC = HSQ_LAYOUT["xacc"]
HSQ_YACC = HSQ_LAYOUT["yacc"]
HSQ_ZACC = HSQ_LAYOUT["zacc"]
HSQ_SIZE = HSQ_LAYOUT.size


@njit(signature="int64(float64, int64, int64)")  # one copy for Python and kernel callers
def _clamp_int(value: float, lo: int, hi: int) -> int:
    """round(value) clamped to lo..hi; ``lo`` for a value that is not finite (what the compiled
    round() gave it when called from Python; inside other kernels it was undefined)."""
    if not math.isfinite(value):
        return lo
    v = round(value)
    return lo if v < lo else hi if v > hi else v


def build_hil_sensor(sample: Any) -> HilSensor:
    """HIL_SENSOR from a SensorSample: all fields filled (held values), flags only for new groups."""
    updated = 0
    if sample.accel_gyro_new:
        updated = _ACCEL_GYRO
    if sample.mag_new:
        updated |= HIL_SENSOR_MAG
    if sample.baro_new:
        updated |= HIL_SENSOR_BARO
    ax, ay, az = sample.accel_frd_m_s2.tolist()
    gx, gy, gz = sample.gyro_frd_rad_s.tolist()
    mx, my, mz = sample.mag_frd_gauss.tolist()
    return HilSensor(
        sample.time_us,
        ax,
        ay,
        az,
        gx,
        gy,
        gz,
        mx,
        my,
        mz,
        sample.pressure_pa / 100.0,
        0.0,
        sample.pressure_alt_m,
        sample.temperature_c,
        updated,
        0,
    )


# HIL_GPS's computed fields as an int64 array (hil_gps_fields), in HilGps order from lat
GPS_LAT, GPS_LON, GPS_ALT, GPS_EPH, GPS_EPV, GPS_VEL, GPS_VN, GPS_VE, GPS_VD, GPS_COG = range(10)
GPS_FIELDS = 10


@njit
def hil_gps_fields(
    rec: np.ndarray,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    eph_m: float,
    epv_m: float,
    ground_speed_m_s: float,
    vn_m_s: float,
    ve_m_s: float,
    vd_m_s: float,
    cog_deg: float,
) -> bool:
    """HIL_GPS's fields in wire units into ``rec`` (``GPS_*``), from SI: the one conversion (Python's
    and the compiled ticks' builders). False (``rec`` not filled) when the position is not finite."""
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and math.isfinite(alt_m)):
        return False
    rec[GPS_LAT] = round(lat_deg * 1e7)
    rec[GPS_LON] = round(lon_deg * 1e7)
    rec[GPS_ALT] = round(alt_m * 1000.0)
    rec[GPS_EPH] = _clamp_int(eph_m * 100.0, 0, UINT16_MAX)
    rec[GPS_EPV] = _clamp_int(epv_m * 100.0, 0, UINT16_MAX)
    rec[GPS_VEL] = _clamp_int(ground_speed_m_s * 100.0, 0, UINT16_MAX - 1)
    rec[GPS_VN] = _clamp_int(vn_m_s * 100.0, INT16_MIN, INT16_MAX)
    rec[GPS_VE] = _clamp_int(ve_m_s * 100.0, INT16_MIN, INT16_MAX)
    rec[GPS_VD] = _clamp_int(vd_m_s * 100.0, INT16_MIN, INT16_MAX)
    rec[GPS_COG] = round(cog_deg * 100.0) % 36000 if math.isfinite(cog_deg) else GPS_COG_UNKNOWN
    return True


def hil_gps_record(time_us: int, fix_type: int, satellites: int, rec: np.ndarray) -> HilGps:
    """The HilGps of :func:`hil_gps_fields`' array."""
    f = rec.tolist()
    return HilGps(time_us, fix_type, f[GPS_LAT], f[GPS_LON], f[GPS_ALT], f[GPS_EPH], f[GPS_EPV],
                  f[GPS_VEL], f[GPS_VN], f[GPS_VE], f[GPS_VD], f[GPS_COG], satellites, 0, 0)  # fmt: skip


def build_hil_gps(sample: Any) -> HilGps | None:
    """HIL_GPS from a SensorSample, or None when the sample has no new GPS reading."""
    if not sample.gps_new:
        return None
    vn, ve, vd = sample.gps_vel_ned_m_s.tolist()
    rec = np.empty(GPS_FIELDS, dtype=np.int64)
    s = sample
    if not hil_gps_fields(rec, s.gps_lat_deg, s.gps_lon_deg, s.gps_alt_m, s.gps_eph_m, s.gps_epv_m,
                          s.gps_ground_speed_m_s, vn, ve, vd, s.gps_cog_deg):  # fmt: skip
        raise ValueError(f"HIL_GPS: position not finite ({sample.gps_lat_deg}, {sample.gps_lon_deg}, "
                         f"{sample.gps_alt_m})")  # fmt: skip
    return hil_gps_record(sample.time_us, sample.gps_fix_type, sample.gps_satellites, rec)


@njit
def hil_state_quaternion_into(
    rec: np.ndarray,
    time_us: int,
    q: np.ndarray,
    rates_frd_rad_s: np.ndarray,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    vel_ned_m_s: np.ndarray,
    accel_frd_m_s2: np.ndarray,
    true_airspeed_m_s: float,
    ind_airspeed_m_s: float,
) -> None:
    """HIL_STATE_QUATERNION in wire units into the array record ``rec`` (``HSQ_*``), from truth in SI."""
    to_mg = 1000.0 / STANDARD_GRAVITY
    rec[HSQ_TIME_USEC] = time_us
    for i in range(4):
        rec[HSQ_ATTITUDE_QUATERNION + i] = q[i]
    rec[HSQ_ROLLSPEED] = rates_frd_rad_s[0]
    rec[HSQ_PITCHSPEED] = rates_frd_rad_s[1]
    rec[HSQ_YAWSPEED] = rates_frd_rad_s[2]
    rec[HSQ_LAT] = round(lat_deg * 1e7)
    rec[HSQ_LON] = round(lon_deg * 1e7)
    rec[HSQ_ALT] = round(alt_m * 1000.0)
    for i in range(3):
        rec[HSQ_VX + i] = _clamp_int(vel_ned_m_s[i] * 100.0, INT16_MIN, INT16_MAX)
    rec[HSQ_IND_AIRSPEED] = _clamp_int(ind_airspeed_m_s * 100.0, 0, UINT16_MAX)
    rec[HSQ_TRUE_AIRSPEED] = _clamp_int(true_airspeed_m_s * 100.0, 0, UINT16_MAX)
    for i in range(3):
        rec[HSQ_XACC + i] = _clamp_int(accel_frd_m_s2[i] * to_mg, INT16_MIN, INT16_MAX)


def hil_state_quaternion_record(rec: np.ndarray) -> HilStateQuaternion:
    """The HilStateQuaternion record of an array record (``HSQ_*``)."""
    v = rec.tolist()
    return HilStateQuaternion(
        int(v[HSQ_TIME_USEC]),
        v[HSQ_ATTITUDE_QUATERNION : HSQ_ATTITUDE_QUATERNION + 4],
        v[HSQ_ROLLSPEED],
        v[HSQ_PITCHSPEED],
        v[HSQ_YAWSPEED],
        int(v[HSQ_LAT]),
        int(v[HSQ_LON]),
        int(v[HSQ_ALT]),
        int(v[HSQ_VX]),
        int(v[HSQ_VY]),
        int(v[HSQ_VZ]),
        int(v[HSQ_IND_AIRSPEED]),
        int(v[HSQ_TRUE_AIRSPEED]),
        int(v[HSQ_XACC]),
        int(v[HSQ_YACC]),
        int(v[HSQ_ZACC]),
    )


def build_hil_state_quaternion(sample: Any) -> HilStateQuaternion:
    """HIL_STATE_QUATERNION from the noise-free truth fields of a SensorSample."""
    rec = np.empty(HSQ_SIZE)
    hil_state_quaternion_into(
        rec,
        sample.time_us,
        np.asarray(sample.truth_quaternion_wxyz, dtype=np.float64),
        np.asarray(sample.truth_rates_frd_rad_s, dtype=np.float64),
        float(sample.truth_lat_deg),
        float(sample.truth_lon_deg),
        float(sample.truth_alt_m),
        np.asarray(sample.truth_vel_ned_m_s, dtype=np.float64),
        np.asarray(sample.truth_accel_frd_m_s2, dtype=np.float64),
        float(sample.truth_true_airspeed_m_s),
        float(sample.truth_ind_airspeed_m_s),
    )
    return hil_state_quaternion_record(rec)


@njit
def _charge_state(remaining_pct: float, cut_off: bool) -> int:
    if cut_off:
        return MAV_BATTERY_CHARGE_STATE_FAILED
    if not math.isfinite(remaining_pct):
        return 0
    if remaining_pct > BATTERY_LOW_PCT:
        return MAV_BATTERY_CHARGE_STATE_OK
    if remaining_pct > BATTERY_CRITICAL_PCT:
        return MAV_BATTERY_CHARGE_STATE_LOW
    if remaining_pct > BATTERY_EMERGENCY_PCT:
        return MAV_BATTERY_CHARGE_STATE_CRITICAL
    return MAV_BATTERY_CHARGE_STATE_EMERGENCY


# BATTERY_STATUS's computed fields as an int64 array (battery_status_fields)
BAT_TEMPERATURE = 0
BAT_VOLTAGES = 1  # BATTERY_VOLTAGES_LEN of them
BAT_CURRENT = BAT_VOLTAGES + BATTERY_VOLTAGES_LEN
BAT_CONSUMED = BAT_CURRENT + 1
BAT_ENERGY = BAT_CONSUMED + 1
BAT_REMAINING = BAT_ENERGY + 1
BAT_CHARGE_STATE = BAT_REMAINING + 1
BAT_VOLTAGES_EXT = BAT_CHARGE_STATE + 1  # BATTERY_VOLTAGES_EXT_LEN of them
BAT_FIELDS = BAT_VOLTAGES_EXT + BATTERY_VOLTAGES_EXT_LEN


@njit
def battery_status_fields(
    rec: np.ndarray,
    cells: int,
    voltage_v: float,
    failed_cell: int,
    failed_cell_voltage_v: float,
    current_a: float,
    consumed_mah: float,
    energy_j: float,
    remaining_pct: float,
    temperature_c: float,
    cut_off: bool,
) -> None:
    """BATTERY_STATUS's fields in wire units into ``rec`` (``BAT_*``), from SI: the one conversion
    (Python's and the compiled ticks' builders; :func:`build_battery_status` says how)."""
    v = voltage_v
    if cells > 0 and math.isfinite(v):
        failed = failed_cell
        if 1 <= failed <= cells and cells > 1 and math.isfinite(failed_cell_voltage_v):
            cell_mv = _clamp_int((v - failed_cell_voltage_v) * 1000.0 / (cells - 1), 0, UINT16_MAX - 1)
            failed_mv = _clamp_int(failed_cell_voltage_v * 1000.0, 0, UINT16_MAX - 1)
        else:
            failed = 0
            cell_mv = _clamp_int(v * 1000.0 / cells, 0, UINT16_MAX - 1)
            failed_mv = 0
        n = min(cells, BATTERY_VOLTAGES_LEN)
        n_ext = min(max(cells - BATTERY_VOLTAGES_LEN, 0), BATTERY_VOLTAGES_EXT_LEN)
        for k in range(BATTERY_VOLTAGES_LEN):
            rec[BAT_VOLTAGES + k] = (failed_mv if k == failed - 1 else cell_mv) if k < n else UINT16_MAX
        for k in range(BATTERY_VOLTAGES_EXT_LEN):
            c = n + k
            rec[BAT_VOLTAGES_EXT + k] = (failed_mv if c == failed - 1 else cell_mv) if k < n_ext else 0
    else:
        for k in range(BATTERY_VOLTAGES_LEN):
            rec[BAT_VOLTAGES + k] = UINT16_MAX
        for k in range(BATTERY_VOLTAGES_EXT_LEN):
            rec[BAT_VOLTAGES_EXT + k] = 0
    i = current_a
    if math.isfinite(i):
        current = _clamp_int(i * 100.0, INT16_MIN, INT16_MAX)
        if current == -1:
            current = 0
    else:
        current = -1
    rec[BAT_CURRENT] = current
    rec[BAT_CONSUMED] = _clamp_int(consumed_mah, 0, INT32_MAX) if math.isfinite(consumed_mah) else -1
    rec[BAT_ENERGY] = _clamp_int(energy_j / 100.0, 0, INT32_MAX) if math.isfinite(energy_j) else -1
    rec[BAT_REMAINING] = _clamp_int(remaining_pct, 0, 100) if math.isfinite(remaining_pct) else -1
    t = temperature_c
    rec[BAT_TEMPERATURE] = _clamp_int(t * 100.0, INT16_MIN, INT16_MAX - 1) if math.isfinite(t) else INT16_MAX
    rec[BAT_CHARGE_STATE] = _charge_state(remaining_pct, cut_off)


def battery_status_record(rec: np.ndarray) -> BatteryStatus:
    """The BatteryStatus of :func:`battery_status_fields`' array."""
    f = rec.tolist()
    return BatteryStatus(
        id=0,
        battery_function=MAV_BATTERY_FUNCTION_ALL,
        type=MAV_BATTERY_TYPE_LIPO,
        temperature=f[BAT_TEMPERATURE],
        voltages=f[BAT_VOLTAGES : BAT_VOLTAGES + BATTERY_VOLTAGES_LEN],
        current_battery=f[BAT_CURRENT],
        current_consumed=f[BAT_CONSUMED],
        energy_consumed=f[BAT_ENERGY],
        battery_remaining=f[BAT_REMAINING],
        time_remaining=0,
        charge_state=f[BAT_CHARGE_STATE],
        voltages_ext=f[BAT_VOLTAGES_EXT : BAT_VOLTAGES_EXT + BATTERY_VOLTAGES_EXT_LEN],
        mode=MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask=0,
    )


def build_battery_status(sample: Any) -> BatteryStatus | None:
    """BATTERY_STATUS from the battery-monitor fields of a SensorSample, or None if not new.

    The pack voltage is split evenly over ``battery_cells`` cells (cells 1..10 in ``voltages``, the
    rest 65535; cells 11..14 in ``voltages_ext``, the rest 0), except a failed cell
    (``battery_failed_cell``, vehicle/power_failures.py), which reads its own voltage while the
    others share the rest. Sentinels are kept unambiguous: a
    measured current that rounds to -1 cA ("unknown") is sent as 0 cA, and a consumed charge or
    energy below zero (noise at rest) is sent as 0.
    """
    if not sample.battery_new:
        return None
    rec = np.empty(BAT_FIELDS, dtype=np.int64)
    battery_status_fields(
        rec,
        sample.battery_cells,
        sample.battery_voltage_v,
        getattr(sample, "battery_failed_cell", 0),
        getattr(sample, "battery_failed_cell_voltage_v", 0.0),
        sample.battery_current_a,
        sample.battery_consumed_mah,
        sample.battery_energy_consumed_j,
        sample.battery_remaining_pct,
        sample.battery_temperature_c,
        bool(sample.battery_cut_off),
    )
    return battery_status_record(rec)


def build_messages(sample: Any) -> tuple[HilSensor | None, HilGps | None, BatteryStatus | None]:
    """(HIL_SENSOR or None if none of its sensors is new, HIL_GPS or None, BATTERY_STATUS or None)."""
    hil_sensor = (
        build_hil_sensor(sample) if (sample.accel_gyro_new or sample.mag_new or sample.baro_new) else None
    )
    return hil_sensor, build_hil_gps(sample), build_battery_status(sample)
