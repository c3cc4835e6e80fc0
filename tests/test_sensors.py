"""Sensor suite: physics of each sensor, integer-time rates, determinism, battery monitor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vehicle.geomag import px4_wmm_field
from vehicle.sensors import SensorParams, SensorSample, SensorSuite
from vehicle.truth import GroundTruth
from vehicle.world import (
    HOME_ALT_M,
    STANDARD_GRAVITY,
    GeodeticOrigin,
    isa_pressure_pa,
    magnetic_field_ned_gauss,
)

NOISELESS = SensorParams(
    accel_noise_m_s2=0.0,
    gyro_noise_rad_s=0.0,
    accel_bias_std_m_s2=0.0,
    gyro_bias_std_rad_s=0.0,
    mag_noise_gauss=0.0,
    mag_bias_gauss=0.0,
    baro_noise_pa=0.0,
    baro_bias_pa=0.0,
    gps_horizontal_noise_m=0.0,
    gps_vertical_noise_m=0.0,
    gps_horizontal_bias_m=0.0,
    gps_vertical_bias_m=0.0,
    gps_velocity_noise_m_s=0.0,
    battery_voltage_noise_v=0.0,
    battery_current_noise_a=0.0,
)


def make_truth(time_us: int = 0, **overrides: object) -> GroundTruth:
    """A vehicle at rest, level, at home, with a healthy 4S pack; override any field by name."""
    values: dict[str, object] = dict(
        time_us=time_us,
        position_ned_m=np.zeros(3),
        velocity_ned_m_s=np.zeros(3),
        acceleration_ned_m_s2=np.zeros(3),
        quaternion_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
        angular_velocity_frd_rad_s=np.zeros(3),
        wind_ned_m_s=np.zeros(3),
        on_ground=True,
        battery_voltage_v=16.0,
        battery_open_circuit_v=16.4,
        battery_current_a=0.0,
        battery_charge_drawn_c=0.0,
        battery_energy_drawn_j=0.0,
        battery_soc=1.0,
        battery_cells_series=4,
        battery_capacity_c=5.0 * 3600.0,
        battery_temperature_c=25.0,
        battery_cut_off=False,
        motor_speed_rad_s=np.zeros(4),
        motor_current_a=np.zeros(4),
        motor_voltage_v=np.zeros(4),
        esc_input_current_a=np.zeros(4),
        rotor_thrust_n=np.zeros(4),
        rail_voltage_v=0.0,
    )
    values.update(overrides)
    return GroundTruth(**values)  # type: ignore[arg-type]


DEFAULTS = SensorParams()


def suite(params: SensorParams = DEFAULTS, seed: int = 1) -> SensorSuite:
    return SensorSuite(params, GeodeticOrigin(), np.random.default_rng(seed))


def yaw_quaternion(yaw_rad: float) -> np.ndarray:
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def roll_quaternion(roll_rad: float) -> np.ndarray:
    return np.array([math.cos(roll_rad / 2), math.sin(roll_rad / 2), 0.0, 0.0])


def test_accelerometer_at_rest_level_reads_minus_g_on_z() -> None:
    s = suite(seed=3)
    readings = np.array(
        [s.sample(make_truth(t)).accel_frd_m_s2 for t in range(0, 10_000_000, 4000)]
    )  # 2500 IMU readings
    mean = readings.mean(axis=0)
    # the mean is truth + the run's constant bias, to within the noise of the mean
    tol = 5 * SensorParams().accel_noise_m_s2 / math.sqrt(len(readings))
    np.testing.assert_allclose(mean - s.accel_bias_frd_m_s2, [0.0, 0.0, -STANDARD_GRAVITY], atol=tol)
    np.testing.assert_allclose(mean, [0.0, 0.0, -STANDARD_GRAVITY], atol=0.1)
    # the noise really has the configured spread
    assert readings.std(axis=0) == pytest.approx([0.05] * 3, rel=0.1)


def test_accelerometer_rotates_specific_force_into_body() -> None:
    s = suite(NOISELESS)
    # rolled +90 deg (right side down): gravity reaction appears on body -y
    rolled = s.sample(make_truth(0, quaternion_wxyz=roll_quaternion(math.pi / 2))).accel_frd_m_s2
    np.testing.assert_allclose(rolled, [0.0, -STANDARD_GRAVITY, 0.0], atol=1e-9)
    # yawed 90 deg (nose east) and accelerating east at 2 m/s^2: body x reads +2
    s = suite(NOISELESS)
    truth = make_truth(
        0, quaternion_wxyz=yaw_quaternion(math.pi / 2), acceleration_ned_m_s2=np.array([0, 2.0, 0])
    )
    np.testing.assert_allclose(s.sample(truth).accel_frd_m_s2, [2.0, 0.0, -STANDARD_GRAVITY], atol=1e-9)
    # free fall reads zero
    s = suite(NOISELESS)
    falling = make_truth(0, acceleration_ned_m_s2=np.array([0.0, 0.0, STANDARD_GRAVITY]))
    np.testing.assert_allclose(s.sample(falling).accel_frd_m_s2, np.zeros(3), atol=1e-9)


def test_gyro_is_body_rates_plus_bias() -> None:
    s = suite(SensorParams(gyro_noise_rad_s=0.0))
    rates = np.array([0.1, -0.2, 0.3])
    gyro = s.sample(make_truth(0, angular_velocity_frd_rad_s=rates)).gyro_frd_rad_s
    np.testing.assert_allclose(gyro, rates + s.gyro_bias_frd_rad_s, atol=1e-12)
    assert np.any(s.gyro_bias_frd_rad_s != 0.0)


def test_magnetometer_rotates_with_yaw() -> None:
    home = GeodeticOrigin()
    field = px4_wmm_field(home.lat_deg, home.lon_deg).ned_gauss()  # the suite's default: WMM at home
    # the world module's constant field for the PX4 home is that lookup, rounded
    np.testing.assert_allclose(field, magnetic_field_ned_gauss(home.lat_deg, home.lon_deg), atol=2e-6)
    level = suite(NOISELESS).sample(make_truth(0)).mag_frd_gauss
    np.testing.assert_allclose(level, field, atol=1e-12)
    yawed = suite(NOISELESS).sample(make_truth(0, quaternion_wxyz=yaw_quaternion(math.pi / 2))).mag_frd_gauss
    # nose east: body x sees the east component, body y (right = south) sees minus north, z unchanged
    np.testing.assert_allclose(yawed, [field[1], -field[0], field[2]], atol=1e-12)
    # a compass heading from the body vector, corrected by the declination, gives the true yaw
    declination = math.degrees(math.atan2(field[1], field[0]))
    heading = math.degrees(math.atan2(-yawed[1], yawed[0])) + declination
    assert heading == pytest.approx(90.0, abs=1e-9)


def test_barometer_and_gps_from_position() -> None:
    s = suite(NOISELESS)
    pos = np.array([100.0, -50.0, -12.0])
    vel = np.array([0.0, 3.0, -1.0])
    sample = s.sample(make_truth(0, position_ned_m=pos, velocity_ned_m_s=vel))
    assert sample.pressure_pa == pytest.approx(isa_pressure_pa(HOME_ALT_M + 12.0))
    assert sample.pressure_alt_m == pytest.approx(HOME_ALT_M + 12.0, abs=1e-6)
    assert sample.temperature_c == pytest.approx(288.15 - 0.0065 * 500.0 - 273.15)
    lat, lon, alt = GeodeticOrigin().ned_to_geodetic(pos)
    assert (sample.gps_lat_deg, sample.gps_lon_deg, sample.gps_alt_m) == pytest.approx((lat, lon, alt))
    assert alt == pytest.approx(500.0)
    np.testing.assert_allclose(sample.gps_vel_ned_m_s, vel)
    assert sample.gps_ground_speed_m_s == pytest.approx(3.0)
    assert sample.gps_cog_deg == pytest.approx(90.0)
    assert (sample.gps_fix_type, sample.gps_satellites) == (3, 10)
    west = suite(NOISELESS).sample(make_truth(0, velocity_ned_m_s=np.array([0.0, -1.0, 0.0])))
    assert west.gps_cog_deg == pytest.approx(270.0)


def _gps_track(params: SensorParams, seconds: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """North and down GPS positions [m] of a vehicle at rest at home, one per 10 Hz reading."""
    s = suite(params, seed=seed)
    origin = GeodeticOrigin()
    north, down = [], []
    for t in range(0, seconds * 1_000_000, 100_000):
        sample = s.sample(make_truth(t))
        ned = origin.geodetic_to_ned(sample.gps_lat_deg, sample.gps_lon_deg, sample.gps_alt_m)
        north.append(ned[0])
        down.append(ned[2])
    return np.array(north), np.array(down)


def test_gps_white_noise_has_configured_spread() -> None:
    no_bias = dataclasses.replace(DEFAULTS, gps_horizontal_bias_m=0.0, gps_vertical_bias_m=0.0)
    north, down = _gps_track(no_bias, 200)  # 2000 readings
    assert np.std(north) == pytest.approx(DEFAULTS.gps_horizontal_noise_m, rel=0.1)
    assert np.std(down) == pytest.approx(DEFAULTS.gps_vertical_noise_m, rel=0.1)


def test_gps_bias_is_first_order_gauss_markov() -> None:
    """With the white noise off the reading is the bias: b[k+1] - phi b[k] must be white with std
    sigma sqrt(1 - phi^2), phi = exp(-T / tau) (T 0.1 s, tau 60 s), and not correlated with b[k]."""
    bias_only = dataclasses.replace(DEFAULTS, gps_horizontal_noise_m=0.0, gps_vertical_noise_m=0.0)
    north, down = _gps_track(bias_only, 600)
    phi = math.exp(-0.1 / DEFAULTS.gps_bias_tau_s)
    for track, sigma in ((north, DEFAULTS.gps_horizontal_bias_m), (down, DEFAULTS.gps_vertical_bias_m)):
        assert track[0] == pytest.approx(phi * 0.0, abs=sigma * math.sqrt(1 - phi * phi) * 5)  # starts at 0
        innovation = track[1:] - phi * track[:-1]
        assert np.std(innovation) == pytest.approx(sigma * math.sqrt(1.0 - phi * phi), rel=0.05)
        assert abs(np.corrcoef(innovation, track[:-1])[0, 1]) < 0.05


def test_gps_drift_rate_passes_ekf2_preflight_check() -> None:
    """EKF2 (gps_checks.cpp) low-passes the GPS position derivative over 10 s while landed and fails
    its preflight check above EKF2_REQ_HDRIFT 0.1 m/s / EKF2_REQ_VDRIFT 0.2 m/s: the defaults stay
    under that for 10 minutes at rest (white noise of 0.3 m alone reads as ~0.3 m/s)."""
    north, down = _gps_track(DEFAULTS, 600, seed=11)
    alpha = 0.1 / 10.0
    rate_n = rate_d = worst_h = worst_v = 0.0
    for k in range(1, len(north)):
        rate_n += alpha * ((north[k] - north[k - 1]) / 0.1 - rate_n)
        rate_d += alpha * ((down[k] - down[k - 1]) / 0.1 - rate_d)
        if k > 100:  # after the filter's own 10 s
            worst_h, worst_v = max(worst_h, abs(rate_n)), max(worst_v, abs(rate_d))
    assert worst_h < 0.1 and worst_v < 0.2


def count_new(times: range, params: SensorParams = DEFAULTS) -> dict[str, int]:
    s = suite(params)
    counts = dict.fromkeys(("accel_gyro_new", "mag_new", "baro_new", "gps_new", "battery_new"), 0)
    for t in times:
        sample = s.sample(make_truth(t))
        for key in counts:
            counts[key] += getattr(sample, key)
    return counts


def test_rates_honoured_over_one_second_of_1khz_truth() -> None:
    counts = count_new(range(0, 1_000_000, 1000))
    assert counts == {"accel_gyro_new": 250, "mag_new": 100, "baro_new": 50, "gps_new": 10, "battery_new": 10}


def test_rates_honoured_when_steps_do_not_divide_the_periods() -> None:
    # 3 ms truth steps: every 4 ms IMU period is still entered exactly once
    counts = count_new(range(0, 1_000_000, 3000))
    assert counts == {"accel_gyro_new": 250, "mag_new": 100, "baro_new": 50, "gps_new": 10, "battery_new": 10}
    # custom rates
    params = SensorParams(imu_rate_hz=200, gps_rate_hz=5, mag_rate_hz=50, baro_rate_hz=20, battery_rate_hz=1)
    counts = count_new(range(0, 2_000_000, 1000), params)
    assert counts == {"accel_gyro_new": 400, "mag_new": 100, "baro_new": 40, "gps_new": 10, "battery_new": 2}


def test_repeated_time_gives_no_new_sample_and_backwards_time_raises() -> None:
    s = suite()
    assert s.sample(make_truth(8000)).accel_gyro_new
    again = s.sample(make_truth(8000))
    assert not (again.accel_gyro_new or again.mag_new or again.baro_new or again.gps_new or again.battery_new)
    with pytest.raises(ValueError):
        s.sample(make_truth(4000))


def run(seed: int) -> list[SensorSample]:
    s = suite(seed=seed)
    truths = [
        make_truth(t, position_ned_m=np.array([0.0, 0.0, -t * 1e-6]), battery_current_a=5.0)
        for t in range(0, 500_000, 1000)
    ]
    return [s.sample(tr) for tr in truths]


def flat(sample: SensorSample) -> list[float]:
    out: list[float] = []
    for name in SensorSample.__slots__:
        value = getattr(sample, name)
        out.extend(np.atleast_1d(np.asarray(value, dtype=float)).tolist())
    return out


def test_same_seed_identical_different_seed_different() -> None:
    a, b, c = run(7), run(7), run(8)
    assert [flat(x) for x in a] == [flat(x) for x in b]
    assert [flat(x) for x in a] != [flat(x) for x in c]
    assert not np.allclose(a[-1].accel_frd_m_s2, c[-1].accel_frd_m_s2)


def test_battery_coulomb_counter_integrates_measured_current() -> None:
    s = suite(seed=11)
    capacity_c = 2.0 * 3600.0
    measured: list[tuple[int, float]] = []
    last = None
    for t in range(0, 30_000_000, 4000):
        true_current = 10.0 + 5.0 * math.sin(t * 1e-6)
        truth = make_truth(
            t,
            battery_current_a=true_current,
            battery_capacity_c=capacity_c,
            battery_soc=0.123,  # the monitor must not read the truth SoC
            battery_charge_drawn_c=999.0,  # nor the truth charge
        )
        last = s.sample(truth)
        if last.battery_new:
            measured.append((t, last.battery_current_a))
            assert last.battery_current_a != true_current  # it is a noisy measurement
    assert last is not None and len(measured) == 300
    integral_c = sum(i * (t1 - t0) * 1e-6 for (t0, _), (t1, i) in zip(measured, measured[1:], strict=False))
    assert last.battery_consumed_mah == pytest.approx(integral_c / 3.6, rel=1e-12)
    assert last.battery_remaining_pct == pytest.approx(100.0 * (1.0 - integral_c / capacity_c), rel=1e-12)
    assert 0.0 < last.battery_remaining_pct < 100.0
    # ~10 A for ~30 s: about 83 mAh
    assert last.battery_consumed_mah == pytest.approx(83.0, rel=0.1)
    assert last.battery_cells == 4
    assert last.battery_temperature_c == 25.0


def test_battery_remaining_clamped_at_zero() -> None:
    s = suite(NOISELESS)
    sample = None
    for t in range(0, 2_000_000, 100_000):
        sample = s.sample(make_truth(t, battery_current_a=100.0, battery_capacity_c=36.0))
    assert sample is not None
    assert sample.battery_consumed_mah == pytest.approx(100.0 * 1.9 / 3.6)
    assert sample.battery_remaining_pct == 0.0


def test_truth_copy_for_hil_state_quaternion() -> None:
    s = suite()
    truth = make_truth(
        0,
        velocity_ned_m_s=np.array([3.0, 4.0, 0.0]),
        wind_ned_m_s=np.array([3.0, 0.0, 0.0]),
        position_ned_m=np.array([0.0, 0.0, -10.0]),
    )
    sample = s.sample(truth)
    np.testing.assert_allclose(sample.truth_accel_frd_m_s2, [0.0, 0.0, -STANDARD_GRAVITY])
    assert sample.truth_alt_m == pytest.approx(HOME_ALT_M + 10.0)
    assert sample.truth_true_airspeed_m_s == pytest.approx(4.0)
    assert 3.8 < sample.truth_ind_airspeed_m_s < 4.0  # thinner air at ~500 m


def test_params_from_dict() -> None:
    p = SensorParams.from_dict({"gps_rate_hz": 5, "baro_noise_pa": 1.5})
    assert (p.gps_rate_hz, p.baro_noise_pa, p.imu_rate_hz) == (5, 1.5, 250)
    assert SensorParams.from_dict({}) == SensorParams()
    with pytest.raises(ValueError, match="gps_rate"):
        SensorParams.from_dict({"gps_rate": 5})
    with pytest.raises(ValueError, match="imu_rate_hz"):
        SensorParams.from_dict({"imu_rate_hz": 0})
    with pytest.raises(ValueError, match="imu_rate_hz"):
        SensorParams.from_dict({"imu_rate_hz": 250.5})
    with pytest.raises(ValueError, match="accel_noise_m_s2"):
        SensorParams.from_dict({"accel_noise_m_s2": -1.0})
