"""Simulated sensors: IMU (accelerometer + gyro), magnetometer, barometer, GPS and battery monitor.

``SensorSuite.sample(truth)`` turns a :class:`~vehicle.truth.GroundTruth` snapshot into a
:class:`SensorSample` (SI units). Which sensors produce a new reading is decided by integer time only:
a sensor with rate r [Hz] fires when ``truth.time_us`` enters a new multiple of ``1_000_000 // r`` µs
(so the first call always fires every sensor, e.g. at t = 0). Between readings a sensor's values are
held. All randomness (constant biases drawn once at construction, white noise per reading) comes from
the ``numpy.random.Generator`` given to the suite, so the same seed and truth sequence give identical
samples.

Frames: world NED, body FRD, quaternion (w, x, y, z) body -> NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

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
)

_KELVIN_OFFSET = 273.15  # [K] 0 degC
_MAX_RATE_HZ = 1_000_000  # [Hz] a period must be at least 1 µs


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
    baro_noise_pa: float = 3.0  # [Pa] white-noise std dev per reading (~0.25 m)
    gps_horizontal_noise_m: float = 0.3  # [m] position noise std dev, north and east each
    gps_vertical_noise_m: float = 0.5  # [m] position noise std dev, down
    gps_velocity_noise_m_s: float = 0.05  # [m/s] velocity noise std dev, each NED axis
    gps_eph_m: float = 0.8  # [m] reported horizontal accuracy (HIL_GPS eph, which PX4 reads as cm)
    gps_epv_m: float = 1.2  # [m] reported vertical accuracy (HIL_GPS epv)
    gps_satellites: int = 10  # [-] satellites visible
    gps_fix_type: int = 3  # [-] GPS_FIX_TYPE (3 = 3D fix)
    battery_voltage_noise_v: float = 0.01  # [V] pack voltage noise std dev
    battery_current_noise_a: float = 0.05  # [A] pack current noise std dev

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "int":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ValueError(f"SensorParams.{f.name} must be an int, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"SensorParams.{f.name} must be a finite number, got {value!r}")
            if f.name.endswith("_rate_hz"):
                if not 0 < value <= _MAX_RATE_HZ:
                    raise ValueError(f"SensorParams.{f.name} must be in 1..{_MAX_RATE_HZ} Hz, got {value}")
            elif value < 0:
                raise ValueError(f"SensorParams.{f.name} must be >= 0, got {value}")
        if self.gps_fix_type > 8:
            raise ValueError(f"SensorParams.gps_fix_type must be 0..8, got {self.gps_fix_type}")
        if self.gps_satellites > 255:
            raise ValueError(f"SensorParams.gps_satellites must be 0..255, got {self.gps_satellites}")

    @classmethod
    def from_dict(cls, d: dict) -> SensorParams:
        """Build from a (possibly partial) dict; missing keys take defaults, unknown keys raise."""
        known = {f.name for f in fields(cls)}
        for key in d:
            if key not in known:
                raise ValueError(f"unknown sensor parameter {key!r} (known: {', '.join(sorted(known))})")
        return cls(**d)


@dataclass(slots=True)
class SensorSample:
    """What the sensors report at ``time_us`` (SI). Arrays are shared between samples: read-only.

    Values of a sensor whose ``*_new`` flag is False are held from its previous reading.
    The ``truth_*`` fields are noise-free ground truth for HIL_STATE_QUATERNION only.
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


class SensorSuite:
    """All sensors of one vehicle; call :meth:`sample` with monotonically non-decreasing times."""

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
        field_model = MagneticField() if mag_field is None else mag_field
        self._mag_ned = magnetic_field_ned_gauss(origin.lat_deg, origin.lon_deg, field_model).tolist()
        # constant per-run biases (drawn once, in this order)
        self.accel_bias_frd_m_s2 = rng.normal(0.0, params.accel_bias_std_m_s2, 3)
        self.gyro_bias_frd_rad_s = rng.normal(0.0, params.gyro_bias_std_rad_s, 3)
        self._period_imu_us = 1_000_000 // params.imu_rate_hz
        self._period_mag_us = 1_000_000 // params.mag_rate_hz
        self._period_baro_us = 1_000_000 // params.baro_rate_hz
        self._period_gps_us = 1_000_000 // params.gps_rate_hz
        self._period_battery_us = 1_000_000 // params.battery_rate_hz
        # index of the period each sensor last fired in (-1: never)
        self._k_imu = self._k_mag = self._k_baro = self._k_gps = self._k_battery = -1
        self._last_time_us: int | None = None
        self._last_battery_time_us: int | None = None
        nan = math.nan
        nan3 = np.full(3, nan)
        self._accel = self._gyro = self._mag = self._gps_vel = nan3
        self._pressure = self._temperature = self._pressure_alt = nan
        self._gps_lat = self._gps_lon = self._gps_alt = self._gps_speed = self._gps_cog = nan
        self._bat_v = self._bat_i = self._bat_remaining = nan
        self._bat_consumed_c = 0.0  # [C]
        self._bat_energy_j = 0.0  # [J]

    def sample(self, truth: GroundTruth) -> SensorSample:
        """Readings at ``truth.time_us`` [µs]: new ones for the sensors that are due, others held."""
        t = truth.time_us
        if self._last_time_us is not None and t < self._last_time_us:
            raise ValueError(f"sensor time went backwards: {t} µs after {self._last_time_us} µs")
        self._last_time_us = t
        p = self.params
        rng = self._rng

        # rotation body -> NED from the quaternion; columns of R are the body axes in NED
        qw, qx, qy, qz = truth.quaternion_wxyz.tolist()
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)

        # specific force f = a - g in NED, then R^T f in FRD
        an, ae, ad = truth.acceleration_ned_m_s2.tolist()
        ad -= STANDARD_GRAVITY
        f_body = np.array(
            [
                r00 * an + r10 * ae + r20 * ad,
                r01 * an + r11 * ae + r21 * ad,
                r02 * an + r12 * ae + r22 * ad,
            ]
        )

        k = t // self._period_imu_us
        accel_gyro_new = k != self._k_imu
        if accel_gyro_new:
            self._k_imu = k
            noise = rng.standard_normal(6)
            self._accel = f_body + self.accel_bias_frd_m_s2 + p.accel_noise_m_s2 * noise[:3]
            rates = truth.angular_velocity_frd_rad_s
            self._gyro = rates + self.gyro_bias_frd_rad_s + p.gyro_noise_rad_s * noise[3:]

        k = t // self._period_mag_us
        mag_new = k != self._k_mag
        if mag_new:
            self._k_mag = k
            bn, be, bd = self._mag_ned
            self._mag = np.array(
                [
                    r00 * bn + r10 * be + r20 * bd,
                    r01 * bn + r11 * be + r21 * bd,
                    r02 * bn + r12 * be + r22 * bd,
                ]
            ) + p.mag_noise_gauss * rng.standard_normal(3)

        pos = truth.position_ned_m
        k = t // self._period_baro_us
        baro_new = k != self._k_baro
        if baro_new:
            self._k_baro = k
            alt = self.origin.alt_m - float(pos[2])
            self._pressure = isa_pressure_pa(alt) + p.baro_noise_pa * rng.standard_normal()
            self._temperature = isa_temperature_k(alt) - _KELVIN_OFFSET
            self._pressure_alt = isa_pressure_altitude_m(self._pressure)

        vel = truth.velocity_ned_m_s
        k = t // self._period_gps_us
        gps_new = k != self._k_gps
        if gps_new:
            self._k_gps = k
            noise = rng.standard_normal(6)
            h, v = p.gps_horizontal_noise_m, p.gps_vertical_noise_m
            pos_meas = pos + np.array([h, h, v]) * noise[:3]
            self._gps_lat, self._gps_lon, self._gps_alt = self.origin.ned_to_geodetic(pos_meas)
            self._gps_vel = vel + p.gps_velocity_noise_m_s * noise[3:]
            vn, ve = float(self._gps_vel[0]), float(self._gps_vel[1])
            self._gps_speed = math.hypot(vn, ve)
            self._gps_cog = math.degrees(math.atan2(ve, vn)) % 360.0

        k = t // self._period_battery_us
        battery_new = k != self._k_battery
        if battery_new:
            self._k_battery = k
            nv, ni = rng.standard_normal(2).tolist()
            self._bat_v = truth.battery_voltage_v + p.battery_voltage_noise_v * nv
            self._bat_i = truth.battery_current_a + p.battery_current_noise_a * ni
            if self._last_battery_time_us is not None:
                dt = (t - self._last_battery_time_us) * 1e-6
                self._bat_consumed_c += self._bat_i * dt
                self._bat_energy_j += self._bat_v * self._bat_i * dt
            self._last_battery_time_us = t
            cap = truth.battery_capacity_c
            if cap > 0.0:
                self._bat_remaining = min(100.0, max(0.0, 100.0 * (1.0 - self._bat_consumed_c / cap)))
            else:
                self._bat_remaining = math.nan

        truth_lat, truth_lon, truth_alt = self.origin.ned_to_geodetic(pos)
        wn, we, wd = truth.wind_ned_m_s.tolist()
        vn_t, ve_t, vd_t = vel.tolist()
        tas = math.sqrt((vn_t - wn) ** 2 + (ve_t - we) ** 2 + (vd_t - wd) ** 2)
        ias = tas * math.sqrt(isa_density_kg_m3(truth_alt) / ISA_RHO0_KG_M3)

        return SensorSample(
            time_us=t,
            accel_gyro_new=accel_gyro_new,
            mag_new=mag_new,
            baro_new=baro_new,
            gps_new=gps_new,
            battery_new=battery_new,
            accel_frd_m_s2=self._accel,
            gyro_frd_rad_s=self._gyro,
            mag_frd_gauss=self._mag,
            pressure_pa=self._pressure,
            temperature_c=self._temperature,
            pressure_alt_m=self._pressure_alt,
            gps_lat_deg=self._gps_lat,
            gps_lon_deg=self._gps_lon,
            gps_alt_m=self._gps_alt,
            gps_vel_ned_m_s=self._gps_vel,
            gps_ground_speed_m_s=self._gps_speed,
            gps_cog_deg=self._gps_cog,
            gps_eph_m=p.gps_eph_m,
            gps_epv_m=p.gps_epv_m,
            gps_satellites=p.gps_satellites,
            gps_fix_type=p.gps_fix_type,
            battery_voltage_v=self._bat_v,
            battery_current_a=self._bat_i,
            battery_consumed_mah=self._bat_consumed_c / 3.6,
            battery_energy_consumed_j=self._bat_energy_j,
            battery_remaining_pct=self._bat_remaining,
            battery_cells=truth.battery_cells_series,
            battery_temperature_c=truth.battery_temperature_c,
            battery_cut_off=truth.battery_cut_off,
            truth_quaternion_wxyz=truth.quaternion_wxyz,
            truth_rates_frd_rad_s=truth.angular_velocity_frd_rad_s,
            truth_lat_deg=truth_lat,
            truth_lon_deg=truth_lon,
            truth_alt_m=truth_alt,
            truth_vel_ned_m_s=vel,
            truth_accel_frd_m_s2=f_body,
            truth_true_airspeed_m_s=tas,
            truth_ind_airspeed_m_s=ias,
        )
