"""World model: ISA atmosphere, NED <-> geodetic, magnetic field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.world import (
    HOME_ALT_M,
    HOME_LAT_DEG,
    HOME_LON_DEG,
    GeodeticOrigin,
    MagneticField,
    isa_density_kg_m3,
    isa_pressure_altitude_m,
    isa_pressure_pa,
    isa_temperature_k,
    magnetic_field_ned_gauss,
)


def test_isa_pressure_against_standard_atmosphere_table() -> None:
    # ICAO standard atmosphere table values
    assert isa_pressure_pa(0.0) == pytest.approx(101325.0, rel=1e-9)
    assert isa_pressure_pa(500.0) == pytest.approx(95461.0, rel=1e-3)
    assert isa_pressure_pa(1000.0) == pytest.approx(89876.0, rel=1e-3)
    assert isa_pressure_pa(11000.0) == pytest.approx(22632.0, rel=1e-3)


def test_isa_pressure_at_px4_home() -> None:
    # 488 m AMSL (PX4 SITL home): 95,598 Pa; note 95,461 Pa is the 500 m value
    assert isa_pressure_pa(HOME_ALT_M) == pytest.approx(95598.0, rel=1e-3)
    assert isa_pressure_pa(HOME_ALT_M) > isa_pressure_pa(500.0)


def test_isa_temperature_density_and_inverse() -> None:
    assert isa_temperature_k(0.0) == pytest.approx(288.15)
    assert isa_temperature_k(11000.0) == pytest.approx(216.65)
    assert isa_density_kg_m3(0.0) == pytest.approx(1.225, rel=1e-4)
    assert isa_density_kg_m3(1000.0) == pytest.approx(1.1117, rel=1e-3)
    for alt in (-100.0, 0.0, 488.0, 3000.0):
        assert isa_pressure_altitude_m(isa_pressure_pa(alt)) == pytest.approx(alt, abs=1e-6)
    # about 12 Pa per metre near the ground
    dp = isa_pressure_pa(HOME_ALT_M) - isa_pressure_pa(HOME_ALT_M + 1.0)
    assert 10.0 < dp < 12.5


def test_geodetic_round_trip_below_a_millimetre_over_a_kilometre() -> None:
    origin = GeodeticOrigin()
    rng = np.random.default_rng(0)
    points = [np.array(p) for p in ([1000.0, 0, 0], [0, 1000.0, 0], [-700.0, 700.0, -120.0])]
    points += list(rng.uniform(-1000.0, 1000.0, (50, 3)))
    for ned in points:
        lat, lon, alt = origin.ned_to_geodetic(ned)
        back = origin.geodetic_to_ned(lat, lon, alt)
        assert np.max(np.abs(back - ned)) < 1e-3


def test_origin_maps_to_home_and_down_is_minus_altitude() -> None:
    origin = GeodeticOrigin()
    assert origin.ned_to_geodetic(np.zeros(3)) == pytest.approx((HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M))
    lat, lon, alt = origin.ned_to_geodetic(np.array([0.0, 0.0, -25.0]))
    assert (lat, lon) == pytest.approx((HOME_LAT_DEG, HOME_LON_DEG))
    assert alt == pytest.approx(HOME_ALT_M + 25.0)


def test_about_111_km_per_degree_of_latitude() -> None:
    origin = GeodeticOrigin()
    north = origin.geodetic_to_ned(HOME_LAT_DEG + 1.0, HOME_LON_DEG, HOME_ALT_M)
    # WGS-84 meridian degree at 47.4 deg is 111.18 km
    assert north[0] == pytest.approx(111_180.0, rel=2e-3)
    assert abs(north[1]) < 1e-6
    # east: a degree of longitude shrinks with cos(latitude): 75.4 km at 47.4 deg
    east = origin.geodetic_to_ned(HOME_LAT_DEG, HOME_LON_DEG + 1.0, HOME_ALT_M)
    assert east[1] == pytest.approx(75_420.0, rel=2e-3)
    # and 1 km north/east moves by the matching fraction of a degree
    lat, lon, _ = origin.ned_to_geodetic(np.array([1000.0, 1000.0, 0.0]))
    assert (lat - HOME_LAT_DEG) * 111_180.0 == pytest.approx(1000.0, rel=2e-3)
    assert (lon - HOME_LON_DEG) * 75_420.0 == pytest.approx(1000.0, rel=2e-3)


def test_origin_rejects_poles() -> None:
    with pytest.raises(ValueError):
        GeodeticOrigin(90.0, 0.0, 0.0)


def test_magnetic_field_at_px4_home() -> None:
    b = magnetic_field_ned_gauss(HOME_LAT_DEG, HOME_LON_DEG)
    horizontal = math.hypot(b[0], b[1])
    # PX4 v1.16 WMM table at the PX4 home: dec 3.405 deg, inc 63.157 deg, 0.4824 gauss
    assert np.linalg.norm(b) == pytest.approx(0.4824, abs=0.0005)
    assert math.degrees(math.atan2(b[2], horizontal)) == pytest.approx(63.157, abs=0.01)
    assert math.degrees(math.atan2(b[1], b[0])) == pytest.approx(3.405, abs=0.01)
    assert b[0] > 0 and b[1] > 0 and b[2] > 0  # north, slightly east, pointing down


def test_magnetic_field_custom_and_out_of_range() -> None:
    field = MagneticField(
        declination_deg=-10.0,
        inclination_deg=-30.0,
        intensity_gauss=0.3,
        ref_lat_deg=-35.0,
        ref_lon_deg=149.0,
    )
    b = magnetic_field_ned_gauss(-35.2, 149.1, field)
    assert np.linalg.norm(b) == pytest.approx(0.3)
    assert b[1] < 0 and b[2] < 0
    with pytest.raises(ValueError):
        magnetic_field_ned_gauss(-35.0, 149.0)  # the default (Zurich) field is not valid in Canberra
