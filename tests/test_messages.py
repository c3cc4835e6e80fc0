"""MAVLink records and builders: wire units, fields_updated groups, battery cell split and sentinels."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from sitl.messages import (
    HIL_SENSOR_ACCEL,
    HIL_SENSOR_BARO,
    HIL_SENSOR_DIFF_PRESS,
    HIL_SENSOR_GYRO,
    HIL_SENSOR_MAG,
    BatteryStatus,
    HilActuatorControls,
    HilGps,
    HilSensor,
    HilStateQuaternion,
    build_battery_status,
    build_hil_gps,
    build_hil_sensor,
    build_hil_state_quaternion,
    build_messages,
)
from vehicle.sensors import SensorSample

GROUPS = (HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, HIL_SENSOR_MAG, HIL_SENSOR_BARO, HIL_SENSOR_DIFF_PRESS)


def make_sample(**overrides: object) -> SensorSample:
    """A SensorSample with every sensor new and round SI values; override any field by name."""
    values: dict[str, object] = dict(
        time_us=123_456_000,
        accel_gyro_new=True,
        mag_new=True,
        baro_new=True,
        gps_new=True,
        battery_new=True,
        accel_frd_m_s2=np.array([0.1, -0.2, -9.8]),
        gyro_frd_rad_s=np.array([0.01, 0.02, -0.03]),
        mag_frd_gauss=np.array([0.21, 0.01, 0.43]),
        pressure_pa=101325.0,
        temperature_c=15.0,
        pressure_alt_m=0.0,
        gps_lat_deg=47.397742,
        gps_lon_deg=8.545594,
        gps_alt_m=488.123,
        gps_vel_ned_m_s=np.array([1.234, -0.5, -0.25]),
        gps_ground_speed_m_s=math.hypot(1.234, -0.5),
        gps_cog_deg=90.0,
        gps_eph_m=0.8,
        gps_epv_m=1.2,
        gps_satellites=10,
        gps_fix_type=3,
        battery_voltage_v=16.8,
        battery_current_a=12.34,
        battery_consumed_mah=321.4,
        battery_energy_consumed_j=12_345.0,
        battery_remaining_pct=87.6,
        battery_cells=4,
        battery_temperature_c=25.0,
        battery_cut_off=False,
        truth_quaternion_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
        truth_rates_frd_rad_s=np.array([0.1, 0.2, 0.3]),
        truth_lat_deg=-35.3632621,
        truth_lon_deg=149.1652374,
        truth_alt_m=584.0,
        truth_vel_ned_m_s=np.array([2.0, -3.0, 0.5]),
        truth_accel_frd_m_s2=np.array([0.0, 0.0, -9.80665]),
        truth_true_airspeed_m_s=5.0,
        truth_ind_airspeed_m_s=4.8,
    )
    values.update(overrides)
    return SensorSample(**values)  # type: ignore[arg-type]


def test_records_have_mavlink_field_names() -> None:
    def names(cls: type) -> list[str]:
        return [f.name for f in fields(cls)]

    assert names(HilSensor) == [
        "time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro", "xmag", "ymag", "zmag",
        "abs_pressure", "diff_pressure", "pressure_alt", "temperature", "fields_updated", "id",
    ]  # fmt: skip
    assert names(HilGps) == [
        "time_usec", "fix_type", "lat", "lon", "alt", "eph", "epv", "vel", "vn", "ve", "vd", "cog",
        "satellites_visible", "id", "yaw",
    ]  # fmt: skip
    assert names(HilStateQuaternion) == [
        "time_usec", "attitude_quaternion", "rollspeed", "pitchspeed", "yawspeed", "lat", "lon", "alt",
        "vx", "vy", "vz", "ind_airspeed", "true_airspeed", "xacc", "yacc", "zacc",
    ]  # fmt: skip
    assert names(BatteryStatus) == [
        "id", "battery_function", "type", "temperature", "voltages", "current_battery", "current_consumed",
        "energy_consumed", "battery_remaining", "time_remaining", "charge_state", "voltages_ext", "mode",
        "fault_bitmask",
    ]  # fmt: skip
    assert names(HilActuatorControls) == ["time_usec", "controls", "mode", "flags"]


def test_hil_sensor_units() -> None:
    m = build_hil_sensor(make_sample())
    assert m.time_usec == 123_456_000
    assert m.abs_pressure == pytest.approx(1013.25, abs=1e-9)  # Pa -> hPa
    assert (m.xacc, m.yacc, m.zacc) == pytest.approx((0.1, -0.2, -9.8))
    assert (m.xgyro, m.ygyro, m.zgyro) == pytest.approx((0.01, 0.02, -0.03))
    assert (m.xmag, m.ymag, m.zmag) == pytest.approx((0.21, 0.01, 0.43))  # gauss stay gauss
    assert m.temperature == 15.0 and m.diff_pressure == 0.0 and m.id == 0
    assert all(type(v) is float for v in (m.xacc, m.zgyro, m.zmag, m.abs_pressure))
    assert build_hil_sensor(make_sample(pressure_pa=95598.0)).abs_pressure == pytest.approx(955.98)


@pytest.mark.parametrize(
    ("imu", "mag", "baro", "expected"),
    [
        (True, True, True, 0x1BFF),
        (True, False, False, 0x3F),
        (True, True, False, 0x1FF),
        (False, False, True, 0x1A00),
        (False, True, False, 0x1C0),
        (True, False, True, 0x1A3F),
    ],
)
def test_fields_updated_sets_whole_groups_of_new_sensors(
    imu: bool, mag: bool, baro: bool, expected: int
) -> None:
    m = build_hil_sensor(make_sample(accel_gyro_new=imu, mag_new=mag, baro_new=baro))
    assert m.fields_updated == expected
    for group in GROUPS:
        assert m.fields_updated & group in (0, group)
    assert not m.fields_updated & HIL_SENSOR_DIFF_PRESS


def test_build_messages_skips_sensors_without_news() -> None:
    quiet = make_sample(accel_gyro_new=False, mag_new=False, baro_new=False, gps_new=False, battery_new=False)
    assert build_messages(quiet) == (None, None, None)
    hil_sensor, gps, battery = build_messages(make_sample(gps_new=False, battery_new=False))
    assert isinstance(hil_sensor, HilSensor) and gps is None and battery is None
    hil_sensor, gps, battery = build_messages(
        make_sample(accel_gyro_new=False, mag_new=False, baro_new=False)
    )
    assert hil_sensor is None and isinstance(gps, HilGps) and isinstance(battery, BatteryStatus)
    assert build_hil_gps(quiet) is None and build_battery_status(quiet) is None


def test_hil_gps_units() -> None:
    m = build_hil_gps(make_sample())
    assert m is not None
    assert (m.lat, m.lon) == (473977420, 85455940)  # degE7
    assert type(m.lat) is int and type(m.lon) is int and type(m.alt) is int
    assert m.alt == 488123  # mm
    assert (m.vn, m.ve, m.vd) == (123, -50, -25)  # cm/s
    assert m.vel == round(math.hypot(123.4, 50.0))
    assert (m.eph, m.epv) == (80, 120)  # cm, as PX4 reads them
    assert m.cog == 9000  # cdeg
    assert (m.fix_type, m.satellites_visible, m.time_usec, m.id, m.yaw) == (3, 10, 123_456_000, 0, 0)
    southern = build_hil_gps(make_sample(gps_lat_deg=-35.3632621, gps_lon_deg=-149.1652374))
    assert southern is not None and (southern.lat, southern.lon) == (-353632621, -1491652374)


def test_hil_gps_cog_range() -> None:
    def cog(deg: float) -> int:
        m = build_hil_gps(make_sample(gps_cog_deg=deg))
        assert m is not None
        return m.cog

    assert cog(0.0) == 0
    assert cog(359.996) == 0  # rounds to 36000 -> wraps to 0, never 36000
    assert cog(359.99) == 35999
    assert cog(math.nan) == 65535


def test_hil_state_quaternion_units() -> None:
    m = build_hil_state_quaternion(make_sample())
    assert m.attitude_quaternion == [1.0, 0.0, 0.0, 0.0]
    assert (m.rollspeed, m.pitchspeed, m.yawspeed) == pytest.approx((0.1, 0.2, 0.3))
    assert (m.lat, m.lon, m.alt) == (-353632621, 1491652374, 584000)
    assert (m.vx, m.vy, m.vz) == (200, -300, 50)
    assert (m.true_airspeed, m.ind_airspeed) == (500, 480)
    assert (m.xacc, m.yacc, m.zacc) == (0, 0, -1000)  # mG: 1 g of specific force at rest
    assert all(type(v) is int for v in (m.lat, m.alt, m.vx, m.zacc, m.true_airspeed))


def test_battery_status_cells_split_and_padding() -> None:
    m = build_battery_status(make_sample())
    assert m is not None
    assert m.voltages == [4200] * 4 + [65535] * 6  # 16.8 V over 4 cells, mV, rest UINT16_MAX
    assert m.voltages_ext == [0, 0, 0, 0]
    assert m.current_battery == 1234  # cA
    assert m.current_consumed == 321  # mAh
    assert m.energy_consumed == 123  # hJ
    assert m.battery_remaining == 88  # %
    assert m.temperature == 2500  # cdegC
    assert (m.id, m.battery_function, m.type, m.charge_state) == (0, 1, 1, 1)
    six = build_battery_status(make_sample(battery_cells=6, battery_voltage_v=22.2))
    assert six is not None and six.voltages == [3700] * 6 + [65535] * 4
    twelve = build_battery_status(make_sample(battery_cells=12, battery_voltage_v=48.0))
    assert twelve is not None
    assert twelve.voltages == [4000] * 10 and twelve.voltages_ext == [4000, 4000, 0, 0]


def test_battery_status_sentinels_and_clamps() -> None:
    m = build_battery_status(
        make_sample(
            battery_temperature_c=math.nan,
            battery_remaining_pct=math.nan,
            battery_current_a=math.nan,
            battery_consumed_mah=math.nan,
            battery_energy_consumed_j=math.nan,
        )
    )
    assert m is not None
    assert m.temperature == 32767 and m.battery_remaining == -1 and m.current_battery == -1
    assert m.current_consumed == -1 and m.energy_consumed == -1
    # a measured -0.01 A must not masquerade as "unknown"
    tiny = build_battery_status(make_sample(battery_current_a=-0.01, battery_consumed_mah=-0.7))
    assert tiny is not None and tiny.current_battery == 0 and tiny.current_consumed == 0
    huge = build_battery_status(make_sample(battery_current_a=500.0, battery_remaining_pct=100.4))
    assert huge is not None and huge.current_battery == 32767 and huge.battery_remaining == 100
    low = build_battery_status(make_sample(battery_remaining_pct=6.0))
    assert low is not None and low.charge_state == 3  # critical (PX4 default thresholds 15/7/5 %)
    cut = build_battery_status(make_sample(battery_cut_off=True))
    assert cut is not None and cut.charge_state == 5  # failed


def test_records_match_pymavlink_and_pack() -> None:
    """Field order is pymavlink's, and every built value fits its wire type (struct.pack would raise)."""
    pytest.importorskip("pymavlink")
    from dataclasses import astuple

    from pymavlink.dialects.v20 import common as mavlink

    link = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    sample = make_sample(battery_cells=12, battery_voltage_v=50.0)
    pairs = [
        (build_hil_sensor(sample), mavlink.MAVLink_hil_sensor_message),
        (build_hil_gps(sample), mavlink.MAVLink_hil_gps_message),
        (build_hil_state_quaternion(sample), mavlink.MAVLink_hil_state_quaternion_message),
        (build_battery_status(sample), mavlink.MAVLink_battery_status_message),
        (HilActuatorControls(1, [0.0] * 16, 129, 1), mavlink.MAVLink_hil_actuator_controls_message),
    ]
    for record, cls in pairs:
        assert [f.name for f in fields(record)] == cls.fieldnames
        packed = cls(*astuple(record)).pack(link)
        decoded = link.decode(bytearray(packed))
        assert decoded.get_type() == cls.msgname


@pytest.mark.parametrize(
    "edit",
    [
        {},
        {"SV_GPS_COG": math.nan, "SV_BAT_I": -0.006, "SV_BAT_CONSUMED_MAH": -3.0},  # sentinels
        {"SV_GPS_VEL": math.nan, "SV_BAT_V": math.nan, "SV_BAT_REMAINING": math.inf},  # not finite
        {"TV_FAILED_CELL": 2.0, "SV_BAT_FAILED_CELL_V": 2.1, "TV_CUT": 1.0},  # a failed cell, cut off
        {"TV_CELLS": 12.0, "TV_FAILED_CELL": 11.0, "SV_BAT_FAILED_CELL_V": 3.0, "TV_TEMP": 1e9},
        {"SV_GPS_SPEED": 1e9, "SV_GPS_COG": -725.25, "SV_BAT_ENERGY_J": 2.5e12, "TV_CELLS": 0.0},
    ],
)
def test_compiled_gps_and_battery_fields_match_the_builders(edit) -> None:
    """The compiled ticks' HIL_GPS / BATTERY_STATUS (sitl.embedded.gps_battery_fields, from the
    sample and truth vectors) are the builders' records of ``current_sample``, sentinels included."""
    import vehicle.sensors as vs
    from sitl.embedded import gps_battery_fields
    from sitl.messages import BAT_FIELDS, GPS_FIELDS, battery_status_record, hil_gps_record
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation

    sim = Simulation(load_scenario("hover"))
    sim.step(100)
    sensors = sim.sensors
    sensors.sample(sim.truth())
    sv, tv = sensors.values, sensors.truth_values
    sv[vs.SV_GPS_NEW] = sv[vs.SV_BATTERY_NEW] = 1.0
    for name, value in edit.items():
        (sv if name.startswith("SV_") else tv)[getattr(vs, name)] = value
    sample = sensors.current_sample(123_000)
    gps, bat = np.zeros(GPS_FIELDS, dtype=np.int64), np.zeros(BAT_FIELDS, dtype=np.int64)
    p = sensors.params
    assert gps_battery_fields(sv, tv, p.gps_eph_m, p.gps_epv_m, gps, bat)
    assert hil_gps_record(123_000, p.gps_fix_type, p.gps_satellites, gps) == build_hil_gps(sample)
    assert battery_status_record(bat) == build_battery_status(sample)
