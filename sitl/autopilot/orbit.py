"""Orbit geometry (MAV_CMD_DO_ORBIT): pure functions of an :class:`Orbit` and the time on the circle.

Angles are measured in the local NED frame from north towards east (so they are headings): the
point at angle ``theta`` is ``centre + radius * (cos theta, sin theta)``. A positive ``speed``
increases ``theta``, which is **clockwise seen from above** (MAVLink: positive radius = clockwise);
the sign of the radius times the sign of the velocity gives the direction (:func:`signed_speed`).

The orbit starts at ``theta0`` with the tangential speed ``v0`` and ramps to ``speed`` at
``accel`` (:func:`arc_length`), so the setpoint never jumps. The position controller has no
acceleration input, so :func:`setpoint` adds to the velocity feed-forward the inward velocity error
that makes the velocity PID command the centripetal acceleration (:func:`centripetal_velocity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

# ORBIT_YAW_BEHAVIOUR (common.xml)
YAW_FRONT_TO_CENTER = 0  # ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TO_CIRCLE_CENTER
YAW_INITIAL_HEADING = 1  # ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING
YAW_UNCONTROLLED = 2  # ORBIT_YAW_BEHAVIOUR_UNCONTROLLED (flown as HOLD_INITIAL_HEADING)
YAW_FRONT_TANGENT = 3  # ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TANGENT_TO_CIRCLE
YAW_RC_CONTROLLED = 4  # ORBIT_YAW_BEHAVIOUR_RC_CONTROLLED (no RC here: flown as HOLD_INITIAL_HEADING)
YAW_UNCHANGED = 5  # ORBIT_YAW_BEHAVIOUR_UNCHANGED: keep the current orbit's behaviour
YAW_BEHAVIOURS = (0, 1, 2, 3, 4, 5)

RADIUS_MIN_M = 1.0  # PX4 FlightTaskOrbit's minimum radius
ACCEL_M_S2 = 1.0  # [m/s^2] tangential speed ramp
MAX_CENTRIPETAL_M_S2 = 3.0  # [m/s^2] speed limit sqrt(a r) (PX4 MPC_ACC_HOR default)


@dataclass(frozen=True, slots=True)
class Orbit:
    """One orbit in the local NED frame [m]; ``speed`` [m/s] is signed (> 0 clockwise from above)."""

    centre_n: float
    centre_e: float
    down: float  # altitude setpoint (NED down) [m]
    radius: float  # > 0 [m]
    speed: float  # signed tangential speed [m/s]
    yaw_behaviour: int = YAW_FRONT_TO_CENTER
    theta0: float = 0.0  # angle of the start point [rad]
    v0: float = 0.0  # signed tangential speed at the start [m/s]
    initial_yaw: float = 0.0  # [rad] for HOLD_INITIAL_HEADING
    accel: float = ACCEL_M_S2  # [m/s^2]


@dataclass(frozen=True, slots=True)
class OrbitSetpoint:
    pos_n: float
    pos_e: float
    pos_d: float
    vel_n: float  # velocity feed-forward [m/s] (tangent + centripetal term)
    vel_e: float
    yaw: float  # [rad]
    yaw_rate: float  # [rad/s] feed-forward; NaN = none


def wrap_pi(a: float) -> float:
    """``a`` wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def signed_speed(radius_m: float, velocity_m_s: float) -> float:
    """Tangential speed with the orbit direction: negative radius or velocity = counter-clockwise."""
    s = abs(velocity_m_s)
    return -s if (radius_m < 0.0) != (velocity_m_s < 0.0) else s


def speed_limit(
    radius_m: float, max_speed_m_s: float, max_centripetal_m_s2: float = MAX_CENTRIPETAL_M_S2
) -> float:
    """Largest tangential speed on a circle of ``radius_m``: ``min(max_speed, sqrt(a_max r))``."""
    return min(max_speed_m_s, math.sqrt(max_centripetal_m_s2 * abs(radius_m)))


def angle_of(centre_n: float, centre_e: float, n: float, e: float, fallback: float = 0.0) -> float:
    """Angle of the point (n, e) about the centre; ``fallback`` when it is (nearly) at the centre."""
    dn, de = n - centre_n, e - centre_e
    if math.hypot(dn, de) < 1e-3:
        return fallback
    return math.atan2(de, dn)


def start_angle(centre_n: float, centre_e: float, n: float, e: float, yaw: float) -> float:
    """Where a vehicle at (n, e) with heading ``yaw`` joins the circle: the nearest point, or, at the
    centre, the point behind it (so that it faces the centre without turning)."""
    return angle_of(centre_n, centre_e, n, e, fallback=wrap_pi(yaw + math.pi))


def point(o: Orbit, theta: float) -> tuple[float, float]:
    """NED (north, east) of the circle point at ``theta``."""
    return o.centre_n + o.radius * math.cos(theta), o.centre_e + o.radius * math.sin(theta)


def speed_at(o: Orbit, t: float) -> float:
    """Signed tangential speed ``t`` seconds after the start (ramp from ``v0`` to ``speed``)."""
    if t <= 0.0:
        return o.v0
    dv = o.speed - o.v0
    t_ramp = abs(dv) / o.accel if o.accel > 0.0 else 0.0
    if t >= t_ramp:
        return o.speed
    return o.v0 + math.copysign(o.accel * t, dv)


def arc_length(o: Orbit, t: float) -> float:
    """Signed distance along the circle ``t`` seconds after the start."""
    if t <= 0.0:
        return 0.0
    dv = o.speed - o.v0
    t_ramp = abs(dv) / o.accel if o.accel > 0.0 else 0.0
    if t <= t_ramp:
        return o.v0 * t + 0.5 * math.copysign(o.accel, dv) * t * t
    return 0.5 * (o.v0 + o.speed) * t_ramp + o.speed * (t - t_ramp)


def angle_at(o: Orbit, t: float) -> float:
    return wrap_pi(o.theta0 + arc_length(o, t) / o.radius)


def centripetal_velocity(speed_m_s: float, radius_m: float, vel_p: float, vel_d: float = 0.0) -> float:
    """Inward velocity error that makes a PID (P ``vel_p``, D on the measurement ``vel_d``) command the
    centripetal acceleration ``v^2 / r`` on the circle (0 when ``vel_p`` is not positive)."""
    if vel_p <= 0.0:
        return 0.0
    return speed_m_s * speed_m_s / radius_m * (1.0 + vel_d) / vel_p


def yaw_at(o: Orbit, theta: float, speed_m_s: float) -> float:
    """Heading setpoint on the circle at ``theta`` for the orbit's yaw behaviour."""
    if o.yaw_behaviour == YAW_FRONT_TO_CENTER:
        return wrap_pi(theta + math.pi)
    if o.yaw_behaviour == YAW_FRONT_TANGENT:
        return wrap_pi(theta + math.copysign(0.5 * math.pi, speed_m_s if speed_m_s != 0.0 else o.speed))
    return o.initial_yaw


def setpoint(o: Orbit, t: float, vel_p: float = 0.0, vel_d: float = 0.0) -> OrbitSetpoint:
    """Position, velocity feed-forward and yaw ``t`` seconds after the orbit started."""
    theta = angle_at(o, t)
    v = speed_at(o, t)
    c, s = math.cos(theta), math.sin(theta)
    inward = centripetal_velocity(v, o.radius, vel_p, vel_d)
    vel_n = -v * s - inward * c
    vel_e = v * c - inward * s
    turning = o.yaw_behaviour in (YAW_FRONT_TO_CENTER, YAW_FRONT_TANGENT)
    return OrbitSetpoint(
        o.centre_n + o.radius * c,
        o.centre_e + o.radius * s,
        o.down,
        vel_n,
        vel_e,
        yaw_at(o, theta, v),
        v / o.radius if turning else math.nan,
    )


def with_start_speed(o: Orbit, v0: float) -> Orbit:
    """The same orbit starting at the tangential speed ``v0`` (the vehicle's when it joins)."""
    return replace(o, v0=float(v0))


def approach_yaw(o: Orbit) -> float:
    """Heading while flying to the start point (the heading the orbit will start with)."""
    return yaw_at(o, o.theta0, o.speed)


def distance_to_start(o: Orbit, n: float, e: float, d: float) -> tuple[float, float]:
    """(horizontal, vertical) distance [m] from (n, e, d) to the start point."""
    sn, se = point(o, o.theta0)
    return math.hypot(n - sn, e - se), abs(d - o.down)


def tangential_speed(theta: float, vel_n: float, vel_e: float) -> float:
    """Signed (clockwise > 0) component of the velocity along the circle at ``theta``."""
    return -vel_n * math.sin(theta) + vel_e * math.cos(theta)
