"""The world the vehicle flies in: gravity, ISA atmosphere, home origin, NED <-> geodetic, Earth field.

Everything here is SI and pure (no state, no randomness).

- Atmosphere: ISA troposphere (valid 0..11 km AMSL): T0 288.15 K, p0 101325 Pa, lapse 0.0065 K/m.
- Geodesy: a local tangent plane at the home origin with the WGS-84 meridian and prime-vertical radii
  of curvature at the origin latitude (equirectangular). See :class:`GeodeticOrigin` for its accuracy.
- Magnetic field: a uniform field for the configured home (declination, inclination, intensity), by
  default PX4's own WMM lookup at home (:mod:`vehicle.geomag`). See :class:`MagneticField`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.jit import njit

STANDARD_GRAVITY = 9.80665  # [m/s^2]
GRAVITY_NED_M_S2 = (0.0, 0.0, STANDARD_GRAVITY)  # [m/s^2, NED] gravity acceleration (points down)

# PX4 SITL default home (Zurich, PX4_HOME_LAT/LON/ALT).
HOME_LAT_DEG = 47.397742  # [deg]
HOME_LON_DEG = 8.545594  # [deg]
HOME_ALT_M = 488.0  # [m AMSL]

# ISA troposphere
ISA_T0_K = 288.15  # [K] sea-level temperature
ISA_P0_PA = 101325.0  # [Pa] sea-level pressure
ISA_LAPSE_K_M = 0.0065  # [K/m] temperature lapse rate
ISA_R_J_KG_K = 287.05287  # [J/(kg K)] specific gas constant of dry air
ISA_RHO0_KG_M3 = ISA_P0_PA / (ISA_R_J_KG_K * ISA_T0_K)  # [kg/m^3] 1.225
_ISA_EXPONENT = STANDARD_GRAVITY / (ISA_R_J_KG_K * ISA_LAPSE_K_M)  # [-] 5.25588

# WGS-84 ellipsoid
WGS84_A_M = 6378137.0  # [m] semi-major axis
WGS84_F = 1.0 / 298.257223563  # [-] flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # [-] first eccentricity squared


@njit
def isa_temperature_k(alt_amsl_m: float) -> float:
    """ISA troposphere temperature [K] at ``alt_amsl_m`` [m] (valid 0..11 km)."""
    return ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m


@njit
def isa_pressure_pa(alt_amsl_m: float) -> float:
    """ISA troposphere static pressure [Pa] at ``alt_amsl_m`` [m] (valid 0..11 km).

    ``p = p0 (1 - L h / T0) ^ (g / (R L))``; 95,598 Pa at 488 m, 95,461 Pa at 500 m.
    """
    return ISA_P0_PA * (1.0 - ISA_LAPSE_K_M * alt_amsl_m / ISA_T0_K) ** _ISA_EXPONENT


@njit
def isa_density_kg_m3(alt_amsl_m: float) -> float:
    """ISA troposphere air density [kg/m^3] at ``alt_amsl_m`` [m] (ideal gas, dry air)."""
    return isa_pressure_pa(alt_amsl_m) / (ISA_R_J_KG_K * isa_temperature_k(alt_amsl_m))


@njit
def isa_pressure_altitude_m(pressure_pa: float) -> float:
    """Pressure altitude [m AMSL] of a static pressure ``pressure_pa`` [Pa] (inverse of ISA)."""
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (pressure_pa / ISA_P0_PA) ** (1.0 / _ISA_EXPONENT))


@njit
def ned_to_geodetic_deg(
    n: float,
    e: float,
    d: float,
    lat0_deg: float,
    lon0_deg: float,
    alt0_m: float,
    north_m_per_rad: float,
    east_m_per_rad: float,
) -> tuple[float, float, float]:
    """NED [m] about an origin (lat0 [deg], lon0 [deg], alt0 [m AMSL]) -> (lat [deg], lon [deg], alt [m]).

    The tangent-plane formula of :class:`GeodeticOrigin` (``north_m_per_rad`` [m/rad] M,
    ``east_m_per_rad`` [m/rad] N cos lat0); compiled so that the sensor model can call it.
    """
    lat = lat0_deg + math.degrees(n / north_m_per_rad)
    lon = lon0_deg + math.degrees(e / east_m_per_rad)
    if lon > 180.0:
        lon -= 360.0
    elif lon < -180.0:
        lon += 360.0
    return lat, lon, alt0_m - d


@dataclass(frozen=True)
class GeodeticOrigin:
    """The home point: origin of the world NED frame, and the NED <-> geodetic conversion.

    The conversion is a local tangent plane (equirectangular) using the WGS-84 meridian radius M and
    prime-vertical radius N at the origin latitude: ``lat = lat0 + n / M``,
    ``lon = lon0 + e / (N cos lat0)``, ``alt = alt0 - d``. It is exactly invertible (the round trip is
    limited only by float rounding, ~1e-9 m over 1 km). Against true ellipsoidal geodesy the error
    is below ~0.2 m horizontally within 1 km of home (it grows with distance squared), and the
    altitude ignores Earth curvature (d^2 / 2R, 8 cm at 1 km). PX4 itself projects on a sphere of
    radius 6,371 km, so its local frame differs from this one by up to ~0.3 % in scale.
    """

    lat_deg: float = HOME_LAT_DEG  # [deg] WGS-84 latitude
    lon_deg: float = HOME_LON_DEG  # [deg] WGS-84 longitude
    alt_m: float = HOME_ALT_M  # [m] altitude AMSL
    _north_m_per_rad: float = field(init=False, repr=False, compare=False)  # [m/rad] M
    _east_m_per_rad: float = field(init=False, repr=False, compare=False)  # [m/rad] N cos(lat0)

    def __post_init__(self) -> None:
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"GeodeticOrigin: lat_deg {self.lat_deg} must be strictly between -90 and 90")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"GeodeticOrigin: lon_deg {self.lon_deg} must be within -180..180")
        s = math.sin(math.radians(self.lat_deg))
        w = 1.0 - WGS84_E2 * s * s
        m = WGS84_A_M * (1.0 - WGS84_E2) / (w * math.sqrt(w))
        n = WGS84_A_M / math.sqrt(w)
        object.__setattr__(self, "_north_m_per_rad", m)
        object.__setattr__(self, "_east_m_per_rad", n * math.cos(math.radians(self.lat_deg)))

    def ned_to_geodetic(self, ned: np.ndarray) -> tuple[float, float, float]:
        """NED position [m] relative to the origin -> (lat [deg], lon [deg], alt [m AMSL])."""
        return ned_to_geodetic_deg(
            float(ned[0]),
            float(ned[1]),
            float(ned[2]),
            self.lat_deg,
            self.lon_deg,
            self.alt_m,
            self._north_m_per_rad,
            self._east_m_per_rad,
        )

    @property
    def radii_m_per_rad(self) -> tuple[float, float]:
        """(M, N cos lat0) [m/rad]: metres per radian of latitude and of longitude at the origin."""
        return self._north_m_per_rad, self._east_m_per_rad

    def geodetic_to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """(lat [deg], lon [deg], alt [m AMSL]) -> NED position [m] relative to the origin, shape (3,)."""
        dlon = lon_deg - self.lon_deg
        if dlon > 180.0:
            dlon -= 360.0
        elif dlon < -180.0:
            dlon += 360.0
        n = math.radians(lat_deg - self.lat_deg) * self._north_m_per_rad
        e = math.radians(dlon) * self._east_m_per_rad
        return np.array([n, e, self.alt_m - alt_m])


@dataclass(frozen=True)
class MagneticField:
    """A uniform Earth magnetic field, valid near the point it was evaluated for.

    Defaults: PX4 v1.16's World Magnetic Model lookup at the PX4 SITL home (47.397742 N, 8.545594 E):
    its ``geo_magnetic_tables.hpp`` (WMM-2020 at 2024.41257, 10 deg grid) bilinearly interpolated
    the way ``geo_mag_declination.cpp`` does, as :func:`vehicle.geomag.px4_wmm_field` computes it
    for any home: declination 3.405 deg, inclination 63.157 deg, intensity 0.48239 gauss. Matching
    PX4's table keeps EKF2's field-strength and inclination checks (and its declination) exact. The
    WMM field changes by about 0.1 deg per 10 km here, so a uniform field is fine within tens of km.
    """

    declination_deg: float = 3.40529  # [deg] east of true north, positive east
    inclination_deg: float = 63.15700  # [deg] below horizontal, positive down
    intensity_gauss: float = 0.482390  # [gauss] total intensity
    ref_lat_deg: float = HOME_LAT_DEG  # [deg] where the values above hold
    ref_lon_deg: float = HOME_LON_DEG  # [deg]
    max_offset_deg: float = 1.0  # [deg] furthest lat/lon from the reference this field may be used

    def ned_gauss(self) -> np.ndarray:
        """The field vector [gauss, NED], shape (3,)."""
        dec = math.radians(self.declination_deg)
        inc = math.radians(self.inclination_deg)
        h = self.intensity_gauss * math.cos(inc)
        return np.array([h * math.cos(dec), h * math.sin(dec), self.intensity_gauss * math.sin(inc)])


PX4_HOME_MAGNETIC_FIELD = MagneticField()


def magnetic_field_ned_gauss(
    lat_deg: float, lon_deg: float, model: MagneticField = PX4_HOME_MAGNETIC_FIELD
) -> np.ndarray:
    """Earth field [gauss, NED] at (lat [deg], lon [deg]), shape (3,).

    The field is uniform (see :class:`MagneticField`); ``lat_deg``/``lon_deg`` are only checked to
    lie within ``model.max_offset_deg`` of the point the field holds for (ValueError otherwise), so
    a scenario with a home far from Zurich must supply its own :class:`MagneticField`.
    """
    far = max(abs(lat_deg - model.ref_lat_deg), abs(lon_deg - model.ref_lon_deg))
    if far > model.max_offset_deg:
        raise ValueError(
            f"magnetic field evaluated for ({model.ref_lat_deg}, {model.ref_lon_deg}) is not valid at "
            f"({lat_deg}, {lon_deg}); supply a MagneticField for this location"
        )
    return model.ned_gauss()
