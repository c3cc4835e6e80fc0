"""The Earth's magnetic field at home from the World Magnetic Model, the way PX4 looks it up.

PX4 v1.16 (``src/lib/world_magnetic_model/geo_magnetic_tables.hpp``) carries WMM-2020 evaluated at
the decimal year 2024.41257 on a 10 x 10 deg latitude/longitude grid (sea level), and
``geo_mag_declination.cpp`` interpolates declination, inclination and total intensity bilinearly
between the four grid points around the vehicle. EKF2 fuses the magnetometer against that table, so
a simulated field that is the table's keeps EKF2's heading, inclination and strength checks exact.

The grid values here are computed, not copied: ``pygeomag`` (a pure-Python port of NOAA's WMM
software, MIT licence, https://github.com/boxpet/pygeomag) with the WMM-2020 coefficient file it
ships (``wmm/WMM_2020.COF``, NOAA NCEI). At the grid points it gives PX4's table entries to within
their quantisation (e.g. 40 N 10 E: declination 3.430 deg, table 629 x 0.005451 = 3.429 deg).
"""

from __future__ import annotations

import math
from functools import lru_cache

from vehicle.world import MagneticField

PX4_WMM_COEFFICIENTS = "wmm/WMM_2020.COF"  # the model of PX4 v1.16's table
PX4_WMM_DECIMAL_YEAR = 2024.41257  # the date PX4 v1.16's table was evaluated at
PX4_WMM_GRID_DEG = 10.0  # SAMPLING_RES of PX4's table
NANOTESLA_PER_GAUSS = 1e5


@lru_cache(maxsize=1)
def _model():  # pygeomag.GeoMag (imported here: only a run with sensors needs it)
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=PX4_WMM_COEFFICIENTS)


@lru_cache(maxsize=512)
def wmm_grid_point(lat_deg: float, lon_deg: float) -> tuple[float, float, float]:
    """(declination [deg], inclination [deg], intensity [gauss]) of the WMM at a grid point, sea level."""
    r = _model().calculate(
        glat=lat_deg, glon=lon_deg, alt=0.0, time=PX4_WMM_DECIMAL_YEAR, allow_date_outside_lifespan=True
    )
    return float(r.d), float(r.i), float(r.f) / NANOTESLA_PER_GAUSS


def px4_wmm_field(lat_deg: float, lon_deg: float) -> MagneticField:
    """The field PX4 v1.16 expects at (lat [deg], lon [deg]): its table's bilinear interpolation.

    As ``geo_mag_declination.cpp``: latitude clamped to -90..90 and the grid cell's south-west corner
    taken with floor (the top row and column fall back one cell), each of declination, inclination
    and intensity interpolated on its own.
    """
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
        raise ValueError(f"magnetic field: lat/lon must be finite, got ({lat_deg}, {lon_deg})")
    g = PX4_WMM_GRID_DEG
    lat = min(max(lat_deg, -90.0), 90.0)
    lon = lon_deg
    if lon > 180.0:
        lon -= 360.0
    elif lon < -180.0:
        lon += 360.0
    lat0 = min(math.floor(lat / g) * g, 90.0 - g)
    lon0 = min(math.floor(lon / g) * g, 180.0 - g)
    ws = min(max((lat - lat0) / g, 0.0), 1.0)
    wl = min(max((lon - lon0) / g, 0.0), 1.0)
    sw = wmm_grid_point(lat0, lon0)
    se = wmm_grid_point(lat0, lon0 + g)
    ne = wmm_grid_point(lat0 + g, lon0 + g)
    nw = wmm_grid_point(lat0 + g, lon0)
    values = []
    for k in range(3):
        south = sw[k] + wl * (se[k] - sw[k])
        north = nw[k] + wl * (ne[k] - nw[k])
        values.append(south + ws * (north - south))
    return MagneticField(
        declination_deg=values[0],
        inclination_deg=values[1],
        intensity_gauss=values[2],
        ref_lat_deg=lat_deg,
        ref_lon_deg=lon_deg,
    )
