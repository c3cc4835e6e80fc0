"""What a client may ask the vehicle to fly to: the checks every inbound target passes at the edge.

Each check returns ``None`` (fine) or the reason in words, naming the field and the allowed range;
the caller turns it into the protocol's refusal (COMMAND_ACK ``MAV_RESULT_DENIED``, MISSION_ACK
``MAV_MISSION_INVALID_PARAM5_X/6_Y/7``, an ignored set-point) plus a STATUSTEXT. Nothing is coerced:
NaN means "not given" only where MAVLink says so (COMMAND_LONG params, which the handlers decide),
never 0; infinities and out-of-range values are refused.

PX4 semantics (v1.16):
- latitude within [-90, 90] deg, longitude within [-180, 180] deg (PX4's ``MissionBlock``/
  ``Geofence`` checks and ``HomePosition::setManually`` reject anything else; ``map_projection``
  is undefined outside);
- the first waypoint of a mission no farther than ``MIS_DIST_1WP`` from the vehicle
  (``FeasibilityChecker::checkHorizontalDistanceToFirstWaypoint``: "First waypoint too far away";
  v1.16 documents it as a warning, here it refuses the upload, as ``sitl fly`` refuses the file);
- every target inside the geofence's ``GF_MAX_HOR_DIST`` / ``GF_MAX_VER_DIST`` of home when they
  are set (> 0; PX4's ``Geofence::isInsidePolygonOrCircle`` / ``checkAll``, used by Navigator for
  DO_REPOSITION and by the feasibility checker for missions).
Beyond PX4, because this vehicle is a battery multicopter and PX4's limits are off by default: a
target farther than :data:`REACH_HOR_M` from the vehicle, higher than :data:`REACH_UP_M` above
home or outside :data:`ALT_AMSL_RANGE_M` is refused (the default iris flies ~20 min at
``MPC_XY_VEL_MAX`` = 12 m/s, about 14 km; no multicopter of this class climbs 5 km).
"""

from __future__ import annotations

import math
from typing import Any

REACH_HOR_M = 50_000.0  # [m] horizontal distance from the vehicle no battery multicopter covers
REACH_UP_M = 5_000.0  # [m] above home
ALT_AMSL_RANGE_M = (-500.0, 9_000.0)  # [m] AMSL: the Dead Sea shore .. above Everest
SPEED_MAX_M_S = 100.0  # [m/s] a velocity set-point beyond this is not a multicopter's
EARTH_RADIUS_M = (
    6_371_000.0  # [m] mean radius (great-circle distance, as PX4's get_distance_to_next_waypoint)
)


def finite(*values: float) -> bool:
    """True when every value is a finite number."""
    return all(math.isfinite(v) for v in values)


def horizontal_distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance [m] between two points [deg] (haversine)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2.0 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def check_lat_lon(lat_deg: float, lon_deg: float, what: str = "target") -> str | None:
    """Latitude/longitude [deg] finite and in range."""
    if not finite(lat_deg, lon_deg):
        return f"{what}: latitude/longitude {lat_deg}/{lon_deg} is not a number"
    if not -90.0 <= lat_deg <= 90.0:
        return f"{what}: latitude {lat_deg:g} deg outside -90..90"
    if not -180.0 <= lon_deg <= 180.0:
        return f"{what}: longitude {lon_deg:g} deg outside -180..180"
    return None


def _param(params: Any, name: str) -> float:
    try:
        return float(params.get(name)) if params is not None and name in params else 0.0
    except Exception:  # noqa: BLE001  (a store without the parameter: the limit is off)
        return 0.0


def check_altitude(
    alt_amsl_m: float, home: tuple[float, float, float] | None, params: Any, what: str = "target"
) -> str | None:
    """Altitude [m AMSL] finite, on Earth, and not above the reach/geofence above home."""
    if not math.isfinite(alt_amsl_m):
        return f"{what}: altitude {alt_amsl_m} is not a number"
    lo, hi = ALT_AMSL_RANGE_M
    if not lo <= alt_amsl_m <= hi:
        return f"{what}: altitude {alt_amsl_m:g} m AMSL outside {lo:g}..{hi:g} m"
    if home is not None and math.isfinite(home[2]):
        up = alt_amsl_m - home[2]
        gf = _param(params, "GF_MAX_VER_DIST")
        if gf > 0.0 and up > gf:
            return f"{what}: {up:.0f} m above home, beyond the geofence GF_MAX_VER_DIST {gf:g} m"
        if up > REACH_UP_M:
            return f"{what}: {up:.0f} m above home, a multicopter climbs at most {REACH_UP_M:g} m"
    return None


def check_reach(
    lat_deg: float,
    lon_deg: float,
    here: tuple[float, float] | None,
    home: tuple[float, float, float] | None,
    params: Any,
    what: str = "target",
) -> str | None:
    """A horizontal target [deg] within the geofence of home and the vehicle's reach from ``here``."""
    why = check_lat_lon(lat_deg, lon_deg, what)
    if why:
        return why
    gf = _param(params, "GF_MAX_HOR_DIST")
    if gf > 0.0 and home is not None and finite(home[0], home[1]):
        d = horizontal_distance_m(home[0], home[1], lat_deg, lon_deg)
        if d > gf:
            return f"{what}: {d:.0f} m from home, outside the geofence GF_MAX_HOR_DIST {gf:g} m"
    ref = here if here is not None and finite(*here) else (home[:2] if home is not None else None)
    if ref is not None and finite(*ref):
        d = horizontal_distance_m(ref[0], ref[1], lat_deg, lon_deg)
        if d > REACH_HOR_M:
            return f"{what}: {d / 1000:.0f} km away, out of reach ({REACH_HOR_M / 1000:g} km)"
    return None


def check_first_waypoint(
    lat_deg: float, lon_deg: float, here: tuple[float, float] | None, params: Any
) -> str | None:
    """PX4's MIS_DIST_1WP: the first waypoint no farther than it from the vehicle (0 = off)."""
    limit = _param(params, "MIS_DIST_1WP")
    if limit <= 0.0 or here is None or not finite(*here):
        return None
    d = horizontal_distance_m(here[0], here[1], lat_deg, lon_deg)
    if d >= limit:
        return f"First waypoint too far away: {d:.0f} m, MIS_DIST_1WP {limit:g} m max"
    return None


def check_int_param(value: float, lo: int, hi: int, what: str) -> tuple[int | None, str | None]:
    """A float parameter that carries an integer in ``lo..hi``: (the integer, None) or (None, why)."""
    if not math.isfinite(value) or value != math.floor(value) or not lo <= value <= hi:
        return None, f"{what} {value} refused: an integer {lo}..{hi}"
    return int(value), None


def check_vector(values: tuple[float, ...], limit: float, what: str) -> str | None:
    """Every component finite and |component| <= limit."""
    if not finite(*values):
        return f"{what} {tuple(values)} is not a number"
    if any(abs(v) > limit for v in values):
        return f"{what} {tuple(round(v, 3) for v in values)} beyond +-{limit:g}"
    return None
