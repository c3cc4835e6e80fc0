"""The magnetic field at home (vehicle/geomag.py) against PX4 v1.16's WMM table.

Reference numbers: PX4-Autopilot v1.16.0 ``src/lib/world_magnetic_model/geo_magnetic_tables.hpp``
(WMM-2020 at 2024.41257): declination in units of 0.00545143529 deg, inclination in
0.00269892697 deg, total intensity in 2.04183477 nT, rows LAT 40 and 50, columns LON 0 and 10.
"""

from __future__ import annotations

import pytest

from vehicle.geomag import px4_wmm_field, wmm_grid_point
from vehicle.world import HOME_LAT_DEG, HOME_LON_DEG, PX4_HOME_MAGNETIC_FIELD

DEC, INC, NT = 0.00545143529, 0.00269892697, 2.04183477
PX4_TABLE = {  # (lat, lon): (declination, inclination, intensity) table entries
    (40, 0): (252, 20340, 22117),
    (40, 10): (629, 20695, 22515),
    (50, 0): (193, 24176, 23819),
    (50, 10): (719, 24404, 24073),
}


@pytest.mark.parametrize("corner", sorted(PX4_TABLE))
def test_grid_points_are_px4s_table_entries(corner):
    dec, inc, f = wmm_grid_point(float(corner[0]), float(corner[1]))
    t_dec, t_inc, t_f = PX4_TABLE[corner]
    assert dec == pytest.approx(t_dec * DEC, abs=DEC)  # within one table step
    assert inc == pytest.approx(t_inc * INC, abs=INC)
    assert f * 1e5 == pytest.approx(t_f * NT, abs=2 * NT)


def test_home_field_is_the_bilinear_lookup_of_the_table():
    f = px4_wmm_field(HOME_LAT_DEG, HOME_LON_DEG)
    ws, wl = (HOME_LAT_DEG - 40.0) / 10.0, (HOME_LON_DEG - 0.0) / 10.0
    for k, unit, value in ((0, DEC, f.declination_deg), (1, INC, f.inclination_deg)):
        sw, se = PX4_TABLE[(40, 0)][k] * unit, PX4_TABLE[(40, 10)][k] * unit
        nw, ne = PX4_TABLE[(50, 0)][k] * unit, PX4_TABLE[(50, 10)][k] * unit
        south, north = sw + wl * (se - sw), nw + wl * (ne - nw)
        assert value == pytest.approx(south + ws * (north - south), abs=2 * unit)
    # the world module's default field is this lookup
    assert f.declination_deg == pytest.approx(PX4_HOME_MAGNETIC_FIELD.declination_deg, abs=1e-4)
    assert f.inclination_deg == pytest.approx(PX4_HOME_MAGNETIC_FIELD.inclination_deg, abs=1e-4)
    assert f.intensity_gauss == pytest.approx(PX4_HOME_MAGNETIC_FIELD.intensity_gauss, abs=1e-5)


def test_southern_hemisphere_home_and_bad_input():
    f = px4_wmm_field(-35.3, 149.1)  # Canberra: field points up, declination east ~12-13 deg
    assert f.inclination_deg < -60.0 and 11.0 < f.declination_deg < 14.0
    with pytest.raises(ValueError, match="finite"):
        px4_wmm_field(float("nan"), 0.0)
