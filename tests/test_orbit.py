"""DO_ORBIT: the geometry of ``sitl.autopilot.orbit`` on its own, the embedded autopilot flying it in
the real Simulation (like tests/test_autopilot.py), and pymavlink COMMAND_INT / COMMAND_LONG through
the endpoint over UDP (non-default port, speed-up). Also: home is set at the first position fix.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from mavlink_util import free_udp_port, reading_until, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from test_autopilot import HOLD, LAND, Flight  # the real Simulation + Autopilot harness

from sitl.autopilot import orbit as og
from sitl.autopilot.types import MAIN_POSCTL, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, SUB_ORBIT, custom_mode

NAN = float("nan")
ORBIT = (MAIN_POSCTL, SUB_ORBIT)
GCS_SYS, GCS_COMP = 245, 190
os.environ.setdefault("MAVLINK20", "1")


# --- geometry ----------------------------------------------------------------------------------
def test_direction_from_the_signs_of_radius_and_velocity():
    assert og.signed_speed(5.0, 2.0) == 2.0
    assert og.signed_speed(-5.0, 2.0) == -2.0
    assert og.signed_speed(5.0, -2.0) == -2.0
    assert og.signed_speed(-5.0, -2.0) == 2.0


@pytest.mark.parametrize("speed", [2.0, -2.0])
def test_positive_speed_is_clockwise_seen_from_above(speed):
    o = og.Orbit(10.0, 20.0, -6.0, 5.0, speed, theta0=0.0, v0=speed)  # start due north of the centre
    sp = og.setpoint(o, 0.5)
    # north of the centre, clockwise (seen from above, north up) moves east
    assert (sp.pos_e - 20.0) * speed > 0.0 and sp.pos_n < 15.0
    assert sp.vel_e * speed > 0.0
    assert sp.pos_d == -6.0


def test_setpoint_on_the_circle_tangent_velocity_and_speed_ramp():
    o = og.Orbit(3.0, -4.0, -10.0, 5.0, 2.0, theta0=1.0, v0=0.0, accel=1.0)
    for t in (0.0, 0.7, 2.0, 5.0, 13.3):
        sp = og.setpoint(o, t)
        rn, re = sp.pos_n - 3.0, sp.pos_e + 4.0
        assert math.hypot(rn, re) == pytest.approx(5.0)
        assert rn * sp.vel_n + re * sp.vel_e == pytest.approx(0.0, abs=1e-9)  # tangent (no vel_p)
        assert math.hypot(sp.vel_n, sp.vel_e) == pytest.approx(min(t, 2.0))  # 1 m/s^2 up to 2 m/s
    # arc length: 2 m during the 2 s ramp, then 2 m/s; one lap 2 pi r after the start
    assert og.arc_length(o, 2.0) == pytest.approx(2.0)
    t_lap = 2.0 + (2 * math.pi * 5.0 - 2.0) / 2.0
    assert og.angle_at(o, t_lap) == pytest.approx(og.wrap_pi(1.0), abs=1e-9)
    assert og.speed_at(og.with_start_speed(o, 3.0), 0.5) == pytest.approx(2.5)  # slows down to 2


def test_centripetal_term_points_inwards():
    o = og.Orbit(0.0, 0.0, 0.0, 5.0, 2.0, theta0=0.0, v0=2.0)
    sp = og.setpoint(o, 0.0, vel_p=1.8, vel_d=0.2)  # at (5, 0): inward is -north
    assert sp.vel_e == pytest.approx(2.0)
    assert sp.vel_n == pytest.approx(-(4.0 / 5.0) * 1.2 / 1.8)
    assert og.centripetal_velocity(2.0, 5.0, 0.0) == 0.0


def test_yaw_behaviours():
    o = og.Orbit(0.0, 0.0, 0.0, 5.0, 2.0, og.YAW_FRONT_TO_CENTER, theta0=0.5 * math.pi, v0=2.0)
    sp = og.setpoint(o, 0.0)  # due east of the centre: facing west, turning at v / r
    assert sp.yaw == pytest.approx(-0.5 * math.pi)
    assert sp.yaw_rate == pytest.approx(0.4)
    t = og.setpoint(og.Orbit(0, 0, 0, 5.0, -2.0, og.YAW_FRONT_TANGENT, theta0=0.0, v0=-2.0), 0.0)
    assert t.yaw == pytest.approx(math.atan2(t.vel_e, t.vel_n))  # facing the way it flies
    h = og.setpoint(og.Orbit(0, 0, 0, 5.0, 2.0, og.YAW_INITIAL_HEADING, 0.0, 2.0, initial_yaw=0.3), 3.0)
    assert h.yaw == 0.3 and math.isnan(h.yaw_rate)


def test_start_point_nearest_or_behind_a_vehicle_at_the_centre():
    assert og.start_angle(0.0, 0.0, 0.0, 7.0, yaw=1.0) == pytest.approx(0.5 * math.pi)
    theta = og.start_angle(0.0, 0.0, 0.0, 0.0, yaw=0.25)  # at the centre: join behind, keep facing
    o = og.Orbit(0.0, 0.0, 0.0, 5.0, 2.0, og.YAW_FRONT_TO_CENTER, theta0=theta)
    assert og.approach_yaw(o) == pytest.approx(0.25)
    assert og.distance_to_start(o, 0.0, 0.0, 1.0) == (pytest.approx(5.0), pytest.approx(1.0))
    assert og.speed_limit(5.0, 12.0) == pytest.approx(math.sqrt(15.0))
    assert og.speed_limit(500.0, 12.0) == 12.0


# --- the autopilot flying it ----------------------------------------------------------------------
def _yaw(f: Flight) -> float:
    w, x, y, z = f.ap.estimator.attitude_rates()[0]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _fly_orbit(f: Flight, centre: np.ndarray, radius: float, velocity: float, alt_rel: float):
    """Orbit, then record (t, pos, yaw) from 2 s after joining the circle until one lap is flown."""
    proj = f.ap.projection()
    lat, lon, _ = proj.to_geodetic(*centre)
    alt_amsl = f.ap.home[2] + alt_rel
    res = f.ap.orbit(radius, velocity, lat, lon, alt_amsl)
    assert res.accepted, res
    assert f.ap.mode == ORBIT and f.ap.status.custom_mode == custom_mode(3, 1) == 0x01030000
    f.run(15.0, lambda: f.ap.orbit_joined)
    assert f.ap.orbit_joined, "never joined the circle"
    f.run(2.0)  # speed ramp (1 m/s^2)
    rec = []
    swept, last = 0.0, None
    t0 = f.t
    while abs(swept) < 2.0 * math.pi and f.t - t0 < 30.0:
        f.run(0.1)
        p = f.pos
        a = math.atan2(p[1] - centre[1], p[0] - centre[0])
        if last is not None:
            swept += og.wrap_pi(a - last)
        last = a
        rec.append((f.t, p, _yaw(f)))
    return rec, swept, f.t - t0


@pytest.mark.parametrize(("radius", "velocity"), [(5.0, 2.0), (-5.0, 2.0)])
def test_orbit_5_m_at_2_m_s_keeps_radius_altitude_and_faces_the_centre(radius, velocity):
    f = Flight()
    f.takeoff(5.0)
    centre = f.pos + np.array([5.0, 0.0, 0.0])  # start on the circle, due south of the centre
    rec, swept, lap_s = _fly_orbit(f, centre, radius, velocity, alt_rel=6.0)
    assert abs(swept) >= 2.0 * math.pi, f"only {math.degrees(swept):.0f} deg in {lap_s:.1f} s"
    assert swept * radius > 0.0  # positive radius: clockwise seen from above (angle increasing)
    assert lap_s < 2 * math.pi * 5.0 / 2.0 * 1.1  # at about 2 m/s
    dist = np.array([math.hypot(p[0] - centre[0], p[1] - centre[1]) for _, p, _ in rec])
    assert np.abs(dist - 5.0).max() < 0.5, f"distance {dist.min():.2f}..{dist.max():.2f} m"
    alt = np.array([f.ap.projection().alt_m - p[2] - f.ap.home[2] for _, p, _ in rec])
    assert np.abs(alt - 6.0).max() < 0.3, f"altitude {alt.min():.2f}..{alt.max():.2f} m"
    yaw_err = [
        math.degrees(og.wrap_pi(math.atan2(centre[1] - p[1], centre[0] - p[0]) - y)) for _, p, y in rec
    ]
    assert np.abs(yaw_err).max() < 10.0, f"yaw off the centre by {np.abs(yaw_err).max():.1f} deg"
    # out-of-range radius refused (orbit continues); hold leaves the orbit
    r = f.ap.orbit(5000.0, 2.0, NAN, NAN, NAN)
    assert r.result == MAV_RESULT_DENIED and "MC_ORBIT_RAD_MAX" in r.reason
    assert f.ap.orbit(0.5, 2.0, NAN, NAN, NAN).result == MAV_RESULT_DENIED
    assert f.ap.mode == ORBIT
    assert f.ap.hold().accepted and f.ap.mode == HOLD


def test_orbit_about_the_current_position_with_defaults_then_land_leaves_it():
    f = Flight(params={"MC_ORBIT_RAD_DEF": 4.0, "MC_ORBIT_VEL_DEF": 1.5})
    f.takeoff(5.0)
    here = f.pos
    here_est = f.ap.estimator.position_velocity()[0].copy()  # where the autopilot sees itself
    assert f.ap.orbit(NAN, NAN, NAN, NAN, NAN, NAN).accepted  # all defaults: centre = here
    o = f.ap.orbit_state
    assert (o.radius, o.speed) == (4.0, 1.5)
    assert o.down == pytest.approx(here_est[2], abs=0.05)  # NaN altitude: the current one
    f.run(12.0)
    assert f.ap.orbit_joined
    assert math.hypot(*(f.pos - here)[:2]) == pytest.approx(4.0, abs=0.5)
    assert f.ap.land().accepted and f.ap.mode == LAND


def test_orbit_denied_on_the_ground_and_home_set_before_arming():
    f = Flight()
    # home at the first valid position, before arming (PX4)
    home = f.ap.home
    assert home is not None and f.ap.status.home == home
    est = f.ap.status.estimate
    assert home[:2] == pytest.approx((est.lat_deg, est.lon_deg), abs=1e-6)
    assert home[2] == pytest.approx(est.alt_amsl_m, abs=0.1)  # the estimate's wander since then
    r = f.ap.orbit(5.0, 2.0, NAN, NAN, NAN)
    assert r.result == MAV_RESULT_DENIED and "not flying" in r.reason
    assert f.ap.arm().accepted
    # re-set at arming on the ground: the same place, to the wander of the estimate of a static
    # vehicle (on the EKF: baro and GPS noise)
    assert f.ap.home[:2] == pytest.approx(home[:2], abs=1e-6)
    assert f.ap.home[2] == pytest.approx(home[2], abs=0.1)
    r = f.ap.orbit(5.0, 2.0, NAN, NAN, NAN)  # armed but landed
    assert r.result == MAV_RESULT_DENIED and f.ap.mode != ORBIT


# --- over MAVLink --------------------------------------------------------------------------------
def _ack(m, cmd, timeout=5.0):
    return wait_for(m, "COMMAND_ACK", lambda a: a.command == cmd, timeout)


@pytest.mark.timeout(120)
def test_pymavlink_do_orbit_command_int_accepted_in_flight():
    from sitl.run_loop import ServedVehicle

    port = free_udp_port()
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=10.0) as v:
        m = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP, dialect="common"
        )
        try:
            m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert wait_for(m, "HEARTBEAT", timeout=20) is not None
            home = wait_for(m, "HOME_POSITION", timeout=20)  # streamed before arming: home at first fix
            assert home is not None and home.latitude != 0
            lat, lon, alt = home.latitude, home.longitude, home.altitude * 1e-3

            def orbit_int(radius: float, z: float):
                m.mav.command_int_send(1, 1, mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_CMD_DO_ORBIT, 0, 0,
                                       radius, 2.0, 0.0, NAN, lat + 500, lon, z)  # fmt: skip
                return _ack(m, mavlink2.MAV_CMD_DO_ORBIT)

            ack = orbit_int(5.0, alt + 6.0)
            assert ack is not None and ack.result == MAV_RESULT_DENIED  # on the ground
            assert wait_for(m, "STATUSTEXT", lambda s: "Orbit denied" in s.text) is not None
            reading_until(m, lambda: v.autopilot.status.gps_fix_type >= 3, 30)
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert _ack(m, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM).result == MAV_RESULT_ACCEPTED
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, *[NAN] * 7)
            assert _ack(m, mavlink2.MAV_CMD_NAV_TAKEOFF).result == MAV_RESULT_ACCEPTED
            hold = custom_mode(*HOLD)
            assert wait_for(m, "HEARTBEAT", lambda h: h.custom_mode == hold and h.get_srcComponent() == 1, 30)
            ack = orbit_int(5.0, alt + 6.0)  # centre 5.6 m north of home, 6 m up (MAVSDK do_orbit)
            assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
            assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)
            hb = wait_for(m, "HEARTBEAT", lambda h: h.get_srcComponent() == 1, 5)
            assert hb.custom_mode == 0x01030000  # PX4 POSCTL (3) / ORBIT (1)
            assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
            o = v.autopilot.orbit_state
            assert (o.radius, o.speed) == (5.0, 2.0)
            assert o.down == pytest.approx(-6.0, abs=0.05)
            # COMMAND_LONG, MAVProxy style "long DO_ORBIT 20000 2": radius out of range -> DENIED
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_DO_ORBIT, 0, 20000, 2, 0, 0, 0, 0, 0)
            assert _ack(m, mavlink2.MAV_CMD_DO_ORBIT).result == MAV_RESULT_DENIED
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 4, 6, 0, 0, 0, 0)  # land
            assert _ack(m, mavlink2.MAV_CMD_DO_SET_MODE).result == MAV_RESULT_ACCEPTED
            assert wait_for(m, "HEARTBEAT", lambda h: h.custom_mode == custom_mode(*LAND), 5) is not None
        finally:
            m.close()
    assert v.error is None
