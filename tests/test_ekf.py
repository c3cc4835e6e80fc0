"""The error-state EKF (sitl/autopilot/ekf.py) on the simulated sensors, against the ground truth.

A static vehicle (no autopilot) feeds its HIL_SENSOR / HIL_GPS records to an EkfEstimator: from a
wrong attitude it converges; a frozen gyro is flagged; a GPS jump is rejected by the innovation gate
and counted. A seeded flight on the EKF keeps its covariance consistent with its errors (NEES).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sitl.autopilot import ekf as E
from sitl.autopilot.estimator import EkfEstimator
from sitl.embedded import EmbeddedAutopilotBackend
from sitl.messages import build_messages
from sitl.runner import backend_task
from sitl.scenario import ScenarioError, scenario_from_dict
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation
from vehicle.sensors import SS_MAG_NED


def _scenario(autopilot: dict | None = None, seed: int = 5, params: dict | None = None) -> object:
    d = {
        "scenario": {"name": "ekf", "airframe": "iris", "fidelity": 4, "seed": seed, "duration_s": 60.0},
        "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
        "input": {"mode": "none", "armed": False},
    }
    if autopilot is not None:
        d["autopilot"] = autopilot
    if params is not None:
        d["params"] = params
    return scenario_from_dict(d)


def _quat_angle_err(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Body-frame rotation vector [rad] from the estimate to the truth (q_true = q_est ⊗ dq)."""
    w1, x1, y1, z1 = q_est
    w2, x2, y2, z2 = q_true
    # conj(q_est) ⊗ q_true
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    y = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
    z = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    v = np.array([x, y, z])
    n = float(np.linalg.norm(v))
    return v * (2.0 * math.atan2(n, w) / n) if n > 1e-12 else 2.0 * v


def _euler_q(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


class _Static:
    """A vehicle on the ground whose sensor records feed an EkfEstimator at 250 Hz."""

    def __init__(self, seed: int = 5) -> None:
        self.sim = Simulation(_scenario(seed=seed))
        self.est = EkfEstimator()
        self.est.set_earth_field(self.sim.sensors.state[SS_MAG_NED : SS_MAG_NED + 3])

    def run(self, seconds: float, edit=None) -> None:
        sim = self.sim
        for _ in range(round(seconds * 250)):
            sim.step(4)
            hs, gps, _bat = build_messages(sim.sample_sensors())
            if edit is not None:
                hs, gps = edit(hs, gps)
            self.est.update(sim.time_us, hs, gps, None)

    def attitude_error_rad(self) -> np.ndarray:
        return _quat_angle_err(self.est.attitude_rates()[0], self.sim.truth().quaternion_wxyz)


def test_static_vehicle_converges_from_a_wrong_attitude():
    v = _Static()
    v.run(0.5)  # aligned on the accelerometer and magnetometer
    assert v.est.valid and np.linalg.norm(v.attitude_error_rad()) < math.radians(3.0)
    E.set_attitude(v.est.state, _euler_q(math.radians(20), math.radians(-15), math.radians(40)), 0.8)
    assert np.linalg.norm(v.attitude_error_rad()) > math.radians(40.0)
    v.run(20.0)
    err = v.attitude_error_rad()
    assert math.hypot(err[0], err[1]) < math.radians(1.0)  # tilt, from the GPS velocity / baro
    assert abs(err[2]) < math.radians(3.0)  # heading, from the magnetometer
    pos, vel = v.est.position_velocity()
    assert np.linalg.norm(vel) < 0.2


def test_stuck_gyro_is_detected():
    v = _Static()
    v.run(2.0)
    assert not v.est.gyro_stuck and v.est.prearm_failure() == ""
    v.sim.set_sensor_failure("gyro", 2)  # FAILURE_TYPE_STUCK in the sensor model
    v.run(0.1)
    assert not v.est.gyro_stuck  # 25 identical readings: not yet
    v.run(0.2)
    assert v.est.gyro_stuck and "gyro fault" in v.est.prearm_failure()
    assert v.est.status_flags() & 2048  # ESTIMATOR_ACCEL_ERROR: an IMU fault on ESTIMATOR_STATUS


def test_gps_jump_is_rejected_by_the_innovation_gate():
    v = _Static()
    v.run(10.0)
    s = v.est.state
    rejected0 = s[E.E_REJ + E.CH_POS]
    jumps = [0]

    def jump(hs, gps):
        if gps is not None:
            jumps[0] += 1
            gps = dataclasses.replace(gps, lat=gps.lat + 4500)  # ~50 m north
        return hs, gps

    v.run(2.0, jump)
    assert jumps[0] >= 15
    assert s[E.E_REJ + E.CH_POS] - rejected0 == jumps[0]  # each fix rejected (N/E gated as a pair)
    assert s[E.E_TEST + E.CH_POS] > 1.0
    pos, _vel = v.est.position_velocity()
    assert np.linalg.norm(pos[:2] - v.sim.truth().position_ned_m[:2]) < 1.5
    v.run(1.0)  # back to good fixes: fused again
    assert s[E.E_TEST + E.CH_POS] < 1.0 and v.est.position_valid


# the EKF's noise set to the simulated sensors' (vehicle/sensors.py SensorParams defaults: white
# noise per reading, and the slow GPS / baro / mag biases as white noise of the same size), through
# the scenario's [params]
MATCHED_NOISE = {
    "EKF2_GYR_NOISE": 0.005,
    "EKF2_ACC_NOISE": 0.05,
    "EKF2_MAG_NOISE": 0.006,
    "EKF2_BARO_NOISE": 0.6,
    "EKF2_GPS_P_NOISE": 0.45,
}


@pytest.mark.parametrize("matched", [False, True])
def test_nees_of_a_seeded_flight_is_consistent(matched):
    table = {
        "takeoff_s": 1.0,
        "takeoff_alt_m": 5.0,
        "mission": [[15.0, 0.0, 5.0], [15.0, 10.0, 8.0]],
        "estimator": "ekf",
    }
    sim = Simulation(_scenario(table, seed=7, params=MATCHED_NOISE if matched else None))
    be = EmbeddedAutopilotBackend(sim)
    sched = Scheduler(sim)
    sched.every(be.rate_hz, backend_task(be, sim))
    est = be.autopilot.estimator
    if matched:  # the [params] reach the filter
        for name, v in MATCHED_NOISE.items():
            assert est.state[E.E_NOISE + E.TUNING_PARAMS.index(name)] == v
    nees = []
    for k in range(6, 61):
        sched.run_until(k * 500_000)
        tr = sim.truth()
        pos, vel = est.position_velocity()
        err = np.concatenate(
            [_quat_angle_err(est.attitude_rates()[0], tr.quaternion_wxyz), tr.velocity_ned_m_s - vel]
        )
        p = est.covariance()[:6, :6]
        nees.append(float(err @ np.linalg.solve(p, err)))
    assert be.autopilot.mode == (4, 4)  # flown on the EKF
    mean = float(np.mean(nees))
    print("mean NEES", mean, "max", max(nees))
    # 6 degrees of freedom: a consistent filter averages ~6 (too small: pessimistic; too large:
    # overconfident, it would reject good measurements). PX4's noise values are pessimistic here.
    if matched:
        assert 2.0 < mean < 12.0, nees
    else:
        assert mean < 12.0, nees


def test_estimator_choice_is_checked():
    with pytest.raises(ScenarioError, match="autopilot.estimator"):
        _scenario({"takeoff_s": 1.0, "estimator": "kalman"})


def test_the_ekf_is_the_default_estimator():
    be = EmbeddedAutopilotBackend(Simulation(_scenario({"takeoff_s": 1.0})))
    assert isinstance(be.autopilot.estimator, EkfEstimator)


def test_static_vehicle_is_ready_to_arm_within_a_fraction_of_a_second():
    """The alignment (mean accelerometer and magnetometer over 0.1 s) leaves a covariance that
    passes the attitude check at once, and the attitude is as good as that covariance says."""
    v = _Static(seed=9)
    v.run(0.3)
    assert v.est.prearm_failure() == ""
    err = _quat_angle_err(v.est.attitude_rates()[0], v.sim.truth().quaternion_wxyz)
    sigma = np.sqrt(np.diag(v.est.covariance())[:3])
    assert np.all(sigma < math.radians(5.0)) and np.all(np.abs(err) < 3.0 * sigma), (err, sigma)
    assert sigma[0] < math.radians(2.0) and sigma[1] < math.radians(2.0)  # tilt: the accel bias over g


def test_ekf2_parameters_are_px4s_and_tune_the_filter():
    from sitl.autopilot import ParameterStore

    store = ParameterStore()
    for name, default in E.TUNING:  # one set of defaults: the store's are the filter's
        assert store.default(name) == default, name
    assert store.definition("EKF2_GPS_P_NOISE").lo == 0.01 and store.definition("EKF2_GPS_P_NOISE").hi == 10.0
    est = EkfEstimator(store)
    store.set("EKF2_MAG_GATE", 4.5)
    assert est.state[E.E_NOISE + E.NZ_GATE_MAG] == 4.5
    with pytest.raises(ScenarioError, match="EKF2_BARO_GATE"):
        _scenario({"takeoff_s": 1.0}, params={"EKF2_BARO_GATE": 0.5})  # below PX4's minimum of 1 SD


def test_estimator_status_and_odometry_carry_the_filter_quality():
    from types import SimpleNamespace

    from pymavlink.dialects.v20 import common as mavlink2

    from bridges.mavlink.streams import estimator_status, odometry

    v = _Static()
    v.run(3.0)
    est = v.est.estimate()
    t = SimpleNamespace(time_us=v.sim.time_us, est=est, hil_gps=None)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    st = mav.decode(bytearray(estimator_status.build(t).pack(mav)))
    assert st.flags & mavlink2.ESTIMATOR_ATTITUDE and st.flags & mavlink2.ESTIMATOR_POS_HORIZ_ABS
    assert 0.0 < st.mag_ratio < 1.0 and 0.0 < st.vel_ratio < 1.0  # innovations, within the gates
    assert 0.0 < st.pos_horiz_accuracy < 2.0
    od = mav.decode(bytearray(odometry.build(t).pack(mav)))
    assert od.estimator_type == 5  # MAV_ESTIMATOR_TYPE_GPS_INS
    assert 0.0 < od.pose_covariance[0] < 4.0 and 0.0 < od.pose_covariance[20] < 0.1  # x, yaw variances
    # the gyro frozen: the IMU fault flag goes out on ESTIMATOR_STATUS
    frozen = dataclasses.replace

    def freeze(hs, gps):
        return frozen(hs, xgyro=0.01, ygyro=0.0, zgyro=0.0), gps

    v.run(0.3, freeze)
    t.est = v.est.estimate()
    st = mav.decode(bytearray(estimator_status.build(t).pack(mav)))
    assert st.flags & mavlink2.ESTIMATOR_ACCEL_ERROR


def _mission_on_ekf(seed: int = 11):
    table = {
        "takeoff_s": 1.0,
        "takeoff_alt_m": 6.0,
        "mission": [[30.0, 0.0, 6.0], [30.0, 30.0, 6.0], [0.0, 30.0, 6.0]],
        "estimator": "ekf",
    }
    sim = Simulation(_scenario(table, seed=seed))
    be = EmbeddedAutopilotBackend(sim)
    sched = Scheduler(sim)
    sched.every(be.rate_hz, backend_task(be, sim))
    return sim, be, sched


def test_gps_outage_mid_mission_holds_altitude_then_lands():
    sim, be, sched = _mission_on_ekf()
    ap = be.autopilot
    est = ap.estimator
    sched.run_until(8_000_000)
    assert ap.mode == (4, 4) and not ap.failsafe.get("position_loss")
    sim.set_sensor_failure("gps", 1)  # FAILURE_TYPE_OFF: the receiver goes silent (no HIL_GPS)
    sched.run_until(9_500_000)  # COM_POS_FS_DELAY 1 s later: altitude only
    texts = [e[2] for e in be.events]
    assert "Failsafe: position lost, holding altitude then landing" in texts
    assert ap.failsafe["position_loss"] and ap.mode == (4, 3)  # HOLD, altitude only
    alt = -sim.truth().position_ned_m[2]
    sched.run_until(12_000_000)
    assert abs(-sim.truth().position_ned_m[2] - alt) < 1.0  # altitude held
    sched.run_until(14_000_000)
    assert ap.mode == (4, 6) and "Failsafe: position lost, landing" in [e[2] for e in be.events]
    sched.run_until(40_000_000)
    assert not ap.armed and sim.truth().on_ground
    assert not est.position_valid
    # the receiver back: after the long outage the filter resets onto its fix
    sim.set_sensor_failure("gps", 0)
    sched.run_until(42_000_000)
    assert est.position_valid and not ap.failsafe["position_loss"]  # over since the disarm
    pos, _vel = est.position_velocity()
    assert np.linalg.norm(pos[:2] - sim.truth().position_ned_m[:2]) < 2.0


def test_touchdown_leaves_the_estimate_on_the_ground():
    """The accelerometer reads the mean specific force over its period (vehicle/sensors.py): the
    ground contact's velocity step at touchdown counts once. Held for a whole IMU period as the last
    1 ms physics step's acceleration, it read 4x the step: the filter climbed at 2 m/s on the ground
    and rejected the GPS velocity for seconds."""
    sim = Simulation(_scenario({"takeoff_s": 1.0, "takeoff_alt_m": 3.0, "estimator": "ekf"}, seed=3))
    be = EmbeddedAutopilotBackend(sim)
    sched = Scheduler(sim)
    sched.every(be.rate_hz, backend_task(be, sim))
    est = be.autopilot.estimator
    after: list[float] = []  # the estimated vertical speed once the truth is on the ground again

    def watch(_t: int) -> None:
        if sim.time_us > 3_000_000 and sim.truth().on_ground:
            after.append(float(est.position_velocity()[1][2]))

    sched.every(50, watch)
    sched.run_until(7_000_000)
    assert -sim.truth().position_ned_m[2] > 2.5 and not after  # flying
    assert be.autopilot.land().accepted
    sched.run_until(20_000_000)
    assert len(after) > 50, "never landed"
    assert max(abs(v) for v in after) < 0.3, max(after, key=abs)
    assert est.state[E.E_REJ + E.CH_VEL] == 0 and abs(est.position_velocity()[0][2]) < 0.5


def test_prearm_checks_of_the_estimate():
    v = _Static()
    v.run(0.05)
    assert "not converged" in v.est.prearm_failure()  # not aligned yet / no GPS
    v.run(3.0)
    assert v.est.prearm_failure() == ""

    def drifting(hs, gps):  # a receiver whose fix walks off at 0.5 m/s
        if gps is not None:
            gps = dataclasses.replace(gps, lat=gps.lat + round((gps.time_usec - 3e6) * 0.5e-6 * 90))
        return hs, gps

    v.run(5.0, drifting)
    assert "GPS horizontal drift" in v.est.prearm_failure()
    w = _Static()
    w.run(3.0)
    w.run(0.2, lambda hs, gps: (dataclasses.replace(hs, xmag=hs.xmag + 0.6), gps))
    assert "mag inconsistent" in w.est.prearm_failure()
    # a receiver reporting 2.5 m of eph: fine for EKF2_REQ_EPH 3 m (PX4's default), not for 2 m
    u = _Static()
    u.run(1.0, lambda hs, gps: (hs, gps and dataclasses.replace(gps, eph=250)))
    assert u.est.prearm_failure() == ""
    u.est.params.set("EKF2_REQ_EPH", 2.0)
    assert u.est.prearm_failure() == "GPS horizontal accuracy 2.50 m above EKF2_REQ_EPH 2.00 m"


@pytest.mark.long
def test_served_vehicle_streams_the_ekf_estimate_to_pymavlink():
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from mavlink_util import command_long, free_udp_port, wait_for
    from pymavlink import mavutil

    from bridges.mavlink import codec
    from sitl.run_loop import ServedVehicle, ground_scenario

    port = free_udp_port()
    scenario = ground_scenario(overrides={"autopilot.estimator": "ekf"})
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=2, scenario=scenario) as v:
        assert isinstance(v.autopilot.estimator, EkfEstimator)
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=245, source_component=190, dialect="common"
        )
        assert wait_for(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, 20) is not None
        st = wait_for(conn, "ESTIMATOR_STATUS", lambda m: m.flags & 16 and m.mag_ratio > 0.0, 20)
        assert st is not None and 0.0 < st.pos_horiz_accuracy < 2.0  # the filter's, not the GPS eph
        # the EKF2_* parameters over the PARAM protocol: read, set (the filter follows), range-checked
        conn.mav.param_request_read_send(1, 1, b"EKF2_MAG_NOISE", -1)
        pv = wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == "EKF2_MAG_NOISE", 10)
        assert pv is not None and pv.param_type == 9 and abs(pv.param_value - 0.05) < 1e-7
        before = [wait_for(conn, "ESTIMATOR_STATUS", timeout=5).mag_ratio for _ in range(10)]
        conn.mav.param_set_send(1, 1, b"EKF2_MAG_NOISE", 1.0, 9)
        echo = wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == "EKF2_MAG_NOISE", 10)
        assert echo is not None and echo.param_value == 1.0
        assert v.autopilot.estimator.state[E.E_NOISE + E.NZ_MAG] == 1.0
        after = [wait_for(conn, "ESTIMATOR_STATUS", timeout=5).mag_ratio for _ in range(10)]
        assert np.mean(after) < np.mean(before) / 20.0, (before, after)  # 20x the noise: 1/400 the ratio
        conn.mav.param_set_send(1, 1, b"EKF2_GPS_P_GATE", 0.5, 9)  # PX4's minimum is 1 SD
        echo = wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == "EKF2_GPS_P_GATE", 10)
        assert echo is not None and echo.param_value == 5.0  # refused, unchanged
        lp = wait_for(conn, "LOCAL_POSITION_NED", timeout=10)
        gp = wait_for(conn, "GLOBAL_POSITION_INT", timeout=10)
        assert abs(lp.x) < 2.0 and abs(lp.z) < 1.0 and gp.lat != 0
        assert command_long(conn, 512, 331).result == 0  # REQUEST_MESSAGE ODOMETRY
        od = wait_for(conn, "ODOMETRY", timeout=10)
        assert od is not None and od.estimator_type == 5 and math.isfinite(od.pose_covariance[0])
        # MAV_CMD_INJECT_FAILURE of the GPS (unit 4, off) and the gyro (unit 0, stuck): the filter's answer
        conn.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", codec.param_to_wire(1, 6), 6)
        assert wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == "SYS_FAILURE_EN", 10) is not None
        assert command_long(conn, 420, 4, 1).result == 0
        lost = wait_for(conn, "ESTIMATOR_STATUS", lambda m: not m.flags & 16, 20)
        assert lost is not None and not v.autopilot.estimator.position_valid
        assert command_long(conn, 420, 0, 2).result == 0
        stuck = wait_for(conn, "ESTIMATOR_STATUS", lambda m: m.flags & 2048, 20)
        assert stuck is not None and v.autopilot.estimator.gyro_stuck
        assert command_long(conn, 420, 0, 1).result == 3  # gyro off: UNSUPPORTED (the IMU paces lockstep)
        conn.close()
    assert v.error is None
