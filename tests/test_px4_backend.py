"""PX4 SITL backend against a pymavlink PX4 stand-in (bridges/px4/standin.py) over loopback TCP.

Ports: the TCP server binds port 0 (a free port) unless a test is about the instance numbering, which
uses a free instance 40 + random (``mavlink_util.px4_instance``, never 4560 itself); BATTERY_STATUS
goes to a UDP listener on a free port.
"""

from __future__ import annotations

import math
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavlink_util import px4_instance
from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import encode, new_link
from bridges.px4 import Px4Backend, Px4Config
from bridges.px4.backend import MAV_COMP_ID_BATTERY
from bridges.px4.standin import MODE_ARMED, MODE_DISARMED, Px4StandIn
from sitl.messages import (
    HIL_SENSOR_ACCEL,
    HIL_SENSOR_BARO,
    HIL_SENSOR_GYRO,
    HIL_SENSOR_MAG,
    HilActuatorControls,
)
from sitl.runner import backend_task, run_scenario
from sitl.scenario import load_scenario
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation

STEP_US = 4000  # one HIL_SENSOR period at 250 Hz
ALL_GROUPS = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO | HIL_SENSOR_MAG | HIL_SENSOR_BARO
ISA_P_488M_HPA = 955.98  # 101325 (1 - 0.0065 * 488 / 288.15)^5.25588 Pa
HOME_LAT_E7, HOME_LON_E7, HOME_ALT_MM = 473977420, 85455940, 488000


def ground_scenario(duration_s: float):
    """The default vehicle resting on the ground at home."""
    return load_scenario(
        "hover",
        {
            "scenario.duration_s": duration_s,
            "initial.position_ned_m": [0.0, 0.0, 0.0],
            "initial.on_ground": True,
        },
    )


class Rig:
    """A started backend, its scheduler running in a thread, and the log lines it printed."""

    def __init__(self, duration_s: float, hot: bool = True, **cfg) -> None:
        cfg.setdefault("port", 0)
        cfg.setdefault("battery", False)
        cfg.setdefault("stall_log_s", 1.0)
        self.lines: list[str] = []
        self.backend = Px4Backend(Px4Config(**cfg), log=self.lines.append)
        self.sim = Simulation(ground_scenario(duration_s))
        self.sched = Scheduler(self.sim)
        task = backend_task(self.backend, self.sim)
        if not hot:  # the per-tick path only: a task without the backend's run_ticks
            task = (lambda fn: lambda time_us: fn(time_us))(task)
        self.sched.every(self.backend.rate_hz, task, "px4")
        self.end_us = round(duration_s * 1e6)
        self.error: BaseException | None = None
        self.backend.start()
        self.host, self.port = self.backend.address
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self.sched.run_until(self.end_us)
        except BaseException as exc:
            self.error = exc

    def standin(self, **kw) -> Px4StandIn:
        return Px4StandIn(self.host, self.port, **kw)

    def join(self, timeout: float = 30.0) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "simulation did not finish (lockstep deadlock?)"
        self.backend.stop()
        if self.error is not None:
            raise self.error


def armed(controls4):
    return lambda _t: (list(controls4) + [0.0] * 12, MODE_ARMED)


# ---------------------------------------------------------------------------------------------------
def test_config_ports_follow_the_px4_instance():
    c = Px4Config()
    assert (c.tcp_port, c.udp_port, c.udp_local_port, c.sysid) == (4560, 14280, 14030, 1)
    c = Px4Config(instance=3)
    assert (c.tcp_port, c.udp_port, c.udp_local_port, c.sysid) == (4563, 14283, 14033, 4)
    assert Px4Config().battery_link_ports == (14130, 14380)  # (ours, PX4's)
    assert Px4Config(instance=3).battery_link_ports == (14133, 14383)
    assert Px4Config(battery_link=False).battery_link_ports is None
    c = Px4Config(instance=3, port=5000, battery_port=15000, battery_local_port=15001, px4_sysid=9)
    assert (c.tcp_port, c.udp_port, c.udp_local_port, c.sysid) == (5000, 15000, 15001, 9)
    assert Px4Config(instance=2, speed_factor=5.0).px4_command() == (
        "PX4_SIM_MODEL=none_iris PX4_PARAM_SIM_BAT_ENABLE=0 PX4_SIM_SPEED_FACTOR=5 bin/px4 -i 2"
    )
    assert Px4Config(battery=False, speed_factor=1.0).px4_command() == "PX4_SIM_MODEL=none_iris bin/px4"
    with pytest.raises(ValueError):
        Px4Config(instance=-1)


def test_handshake_through_run_scenario():
    """HEARTBEAT answered, SET_MESSAGE_INTERVAL ACKed and honoured, first HIL_SENSOR id 0 at one step."""
    lines: list[str] = []
    backend = Px4Backend(Px4Config(port=0, battery=False), log=lines.append)
    box: dict = {}

    def standin_when_listening():
        while backend._listener is None:  # run_scenario calls start()
            time.sleep(0.001)
        box["si"] = si = Px4StandIn(*backend.address)
        si.run()

    t = threading.Thread(target=standin_when_listening, daemon=True)
    t.start()
    result = run_scenario(ground_scenario(0.4), progress=False, backend=backend)
    t.join(10)
    si = box["si"]
    assert not result.interrupted and result.summary["sim_time_s"] == pytest.approx(0.4)
    assert any("waiting for PX4" in ln and "make px4_sitl none_iris" in ln for ln in lines)
    assert len(si.log.heartbeats) >= 1
    acks = [a for a in si.log.acks if a.command == 511]
    assert len(acks) == 1 and acks[0].result == mavlink2.MAV_RESULT_ACCEPTED
    first = si.log.sensors[0]
    assert first.id == 0 and first.time_usec == STEP_US and first.fields_updated == ALL_GROUPS
    # HIL_STATE_QUATERNION honoured at the requested 5000 us: 200 Hz against 250 Hz sensors
    n_s, n_q = len(si.log.sensors), len(si.log.state_quaternion)
    assert n_s >= 95 and 0.75 * n_s <= n_q <= 0.85 * n_s
    q = si.log.state_quaternion[-1]
    assert q.attitude_quaternion[0] == pytest.approx(1.0, abs=1e-3) and q.zacc == pytest.approx(-1000, abs=5)
    assert backend._listener is None  # stopped by the runner


def test_lockstep_ordering_freerun_then_exact_steps():
    """Free-run (paced to real time) before the first answer; then never a sensor before the answer."""
    rig = Rig(1.0)
    rng = random.Random(5)
    si = rig.standin(answer_from=25, delay_s=lambda i: rng.choice((0.0, 0.0, 0.002)))
    t0 = time.perf_counter()
    si.start()
    rig.join()
    si.join()
    times = [m.time_usec for m in si.log.sensors]
    assert times[0] == STEP_US and all(b - a == STEP_US for a, b in zip(times, times[1:], strict=False))
    assert times[-1] == 1_000_000  # the tick at the end time sends too (and waits for its answer)
    # the 25 unanswered free-run sensors were paced (25 steps = 0.1 s of sim at real time)
    assert time.perf_counter() - t0 >= 0.09
    # after the first answer: each sensor (rx) is followed by its answer (tx) before the next rx
    # (sensors sent during free-run and still queued at the stand-in are answered first: skip that
    # backlog, which the free-run pacing keeps to a few steps, up to the first moment nothing is pending)
    ev = [(d, t) for d, kind, t in si.log.events if kind in ("HIL_SENSOR", "HIL_ACTUATOR_CONTROLS")]
    first_tx = next(i for i, e in enumerate(ev) if e[0] == "tx")
    pending = sum(1 for d, _ in ev[:first_tx] if d == "rx") - 25  # received, to be answered
    k = first_tx
    while True:
        pending += 1 if ev[k][0] == "rx" else -1
        k += 1
        if pending == 0:
            break
    # backlog of a few free-run steps (each 4 ms stall of a loaded test machine adds one)
    assert k - first_tx <= 40
    tail = ev[k:]
    assert len(tail) > 300
    for k in range(0, len(tail) - 1, 2):
        (d1, t1), (d2, t2) = tail[k], tail[k + 1]
        assert (d1, d2) == ("rx", "tx") and t1 == t2, f"at {k}: {tail[k : k + 4]}"
    assert rig.backend.stats.lockstep_steps >= len(times) - 25 - 40  # all but free-run and backlog
    assert any("lockstep on" in ln for ln in rig.lines)


def test_hot_path_flies_exactly_as_the_per_tick_path(monkeypatch):
    """The scheduler's hot path (``run_ticks``: the bridge runs its lockstep ticks and the physics
    between them itself) gives PX4 the same sensor frames and the vehicle the same state as
    ``on_tick`` per scheduler firing. PX4 commands lift-off from 0.5 s, so which command is applied
    after which physics step shows in the flight."""
    hot_ticks = []
    run_ticks = Px4Backend.run_ticks

    def counted(self, time_us, n):
        done = run_ticks(self, time_us, n)
        hot_ticks.append(done)
        return done

    monkeypatch.setattr(Px4Backend, "run_ticks", counted)

    def controls(t):
        if t < 500_000:
            return [0.0] * 16, MODE_DISARMED
        return [0.70, 0.66, 0.68, 0.69] + [0.0] * 12, MODE_ARMED

    flights = []
    for hot in (True, False):
        rig = Rig(1.0, hot=hot)
        si = rig.standin(controls=controls)
        si.start()
        rig.join()
        si.join()
        later = [
            [m.to_dict() for m in msgs if m.time_usec >= 500_000]
            for msgs in (si.log.sensors, si.log.state_quaternion, si.log.gps)
        ]
        flights.append((later, rig.sim.x.copy(), rig.sim.time_us))
        if hot:
            assert sum(hot_ticks) > 100  # the hot path ran (most of the lockstep ticks)
            hot_ticks.clear()
    (hot_msgs, hot_x, hot_t), (tick_msgs, tick_x, tick_t) = flights
    assert hot_ticks == [] and hot_t == tick_t == 1_000_000
    assert [len(m) for m in hot_msgs] == [len(m) for m in tick_msgs] and len(hot_msgs[0]) == 126
    assert hot_msgs == tick_msgs
    assert hot_x[2] < -0.05  # climbing (NED down < 0): the commands were applied
    assert hot_x.tolist() == tick_x.tolist()


def test_speed_factor_paces_lockstep():
    rig = Rig(0.25, speed_factor=1.0)
    si = rig.standin()
    t0 = time.perf_counter()
    si.start()
    rig.join()
    si.join()
    assert time.perf_counter() - t0 >= 0.2


def test_units_at_rest_at_home_and_fields_updated_groups():
    rig = Rig(1.0)
    si = rig.standin()
    si.start()
    rig.join()
    si.join()
    sensors = si.log.sensors
    assert len(sensors) == 250  # t = 4 ms .. 1 s
    for m in sensors:
        f = m.fields_updated
        assert m.id == 0
        assert f & ~ALL_GROUPS == 0
        for group in (HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, HIL_SENSOR_MAG, HIL_SENSOR_BARO):
            assert f & group in (0, group), hex(f)
        assert f & (HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO) == HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO  # IMU 250 Hz
    n_mag = sum(1 for m in sensors if m.fields_updated & HIL_SENSOR_MAG)
    n_baro = sum(1 for m in sensors if m.fields_updated & HIL_SENSOR_BARO)
    assert n_mag == 101 and n_baro == 51  # 100 Hz and 50 Hz over [4 ms, 1 s] (t = 0 sends nothing)
    zacc = [m.zacc for m in sensors]
    assert sum(zacc) / len(zacc) == pytest.approx(-9.81, abs=0.1)
    assert all(abs(m.xacc) < 0.3 and abs(m.yacc) < 0.3 for m in sensors)
    assert all(abs(m.xgyro) < 0.03 for m in sensors)
    p = [m.abs_pressure for m in sensors]
    assert sum(p) / len(p) == pytest.approx(ISA_P_488M_HPA, abs=1.0)
    assert sensors[-1].pressure_alt == pytest.approx(488.0, abs=3.0)
    assert sensors[-1].temperature == pytest.approx(15.0 - 0.0065 * 488, abs=0.1)
    mag = [math.sqrt(m.xmag**2 + m.ymag**2 + m.zmag**2) for m in sensors]
    assert sum(mag) / len(mag) == pytest.approx(0.482, abs=0.01)
    assert sensors[-1].zmag > 0.4  # inclination 63 deg: mostly down, level vehicle


def test_gps_units_and_rate():
    rig = Rig(2.0)
    si = rig.standin()
    si.start()
    rig.join()
    si.join()
    gps = si.log.gps
    assert len(gps) == 21  # 10 Hz over [4 ms, 2 s]: at 4 ms (first sample), 0.1 s, ..., 2 s
    times = [g.time_usec for g in gps]
    assert times[0] == STEP_US and times[1:] == [100_000 * k for k in range(1, 21)]
    for g in gps:
        assert g.fix_type == 3 and g.satellites_visible == 10
        assert abs(g.lat - HOME_LAT_E7) < 200 and abs(g.lon - HOME_LON_E7) < 300  # < ~2 m
        assert abs(g.alt - HOME_ALT_MM) < 3000  # mm
        assert g.eph == 80 and g.epv == 120  # cm, as PX4 reads them
        assert abs(g.vn) < 30 and abs(g.ve) < 30 and abs(g.vd) < 30 and g.vel < 40  # cm/s
        assert 0 <= g.cog < 36000


def test_armed_mapping_and_motor_order(iris):
    """Index 0 alone spins the front-right rotor; the same command disarmed spins nothing."""
    fr = iris.rotors[0].position_frd_m if hasattr(iris.rotors[0], "position_frd_m") else None
    if fr is None:
        fr = iris.rotors[0].position_frd
    assert fr[0] > 0 and fr[1] > 0  # PX4 none_iris motor 1 (index 0): front-right
    rig = Rig(0.5)
    si = rig.standin(controls=armed([0.6, 0.0, 0.0, 0.0]))
    si.start()
    rig.join()
    si.join()
    w = rig.sim.truth().motor_speed_rad_s
    assert w[0] > 50.0 and all(abs(v) < 1e-9 for v in w[1:]), w
    assert rig.sim.armed and rig.backend.actuator_command().mode & 128

    rig = Rig(0.5)
    si = rig.standin(controls=lambda _t: ([0.6] + [0.0] * 15, MODE_DISARMED))
    si.start()
    rig.join()
    si.join()
    assert not rig.sim.armed and all(abs(v) < 1e-9 for v in rig.sim.truth().motor_speed_rad_s)


def test_disconnect_freezes_and_reconnect_resumes():
    rig = Rig(1.0)
    first = rig.standin(controls=armed([0.3] * 4), stop_after=50)
    first.start()
    first.join()
    deadline = time.monotonic() + 5
    while rig.backend.stats.disconnects == 0 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert rig.backend.stats.disconnects == 1
    frozen_at = rig.sim.time_us
    time.sleep(0.3)
    assert rig.sim.time_us == frozen_at  # frozen while PX4 is away
    cmd = rig.backend.actuator_command()
    assert cmd.mode == 0 and not any(cmd.controls)  # motors off from the disconnect on
    assert any("disconnected" in ln and "frozen" in ln for ln in rig.lines)
    second = rig.standin()
    second.start()
    rig.join()
    second.join()
    t1 = [m.time_usec for m in first.log.sensors]
    t2 = [m.time_usec for m in second.log.sensors]
    assert t2[0] > t1[-1] and all(b - a == STEP_US for a, b in zip(t2, t2[1:], strict=False))
    assert t2[-1] == 1_000_000  # the run resumed and finished
    assert len(second.log.heartbeats) >= 1 and rig.backend.stats.connections == 2
    assert not rig.sim.armed  # the new PX4 commanded disarmed


def _actuator_frame(link, t: int, corrupt: bool = False) -> bytes:
    raw = bytearray(encode(link, HilActuatorControls(t, [0.5] * 16, MODE_ARMED, 1)))
    if corrupt:
        raw[20] ^= 0xFF
    return bytes(raw)


def test_malformed_bytes_are_dropped_without_losing_sync():
    """Garbage, bad CRC, unknown ids and truncated frames before the answers never stall lockstep."""
    rng = random.Random(11)
    junk_link = new_link(1, 1)

    def inject(i: int) -> bytes:
        kind = i % 5
        if kind == 0:
            return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
        if kind == 1:
            return _actuator_frame(junk_link, 1 << 40, corrupt=True)  # bad CRC, absurd time
        if kind == 2:  # MAVLink 2 header with an unknown message id and a long length
            return bytes([0xFD, 0xF0, 0, 0, 0, 1, 1, 0x55, 0x55, 0x55]) + b"\x00" * 7
        if kind == 3:  # truncated frame claiming 267 bytes: the real answer follows inside that length
            return mavlink2.MAVLink_encapsulated_data_message(7, [0x11] * 253).pack(junk_link)[:40]
        return b"\xfd\xff" + bytes(rng.randrange(256) for _ in range(5))  # marker + huge length, cut

    rig = Rig(1.0)
    si = rig.standin(inject=inject)
    si.start()
    rig.join()
    si.join()
    st = rig.backend.stats
    n = len(si.log.sensors)
    assert n == 250 and si.log.answers == n
    assert st.actuators_received == n  # every real answer delivered, none invented
    # free-run lasts until the first answer is in: one tick on an idle machine, a few under load
    assert n - 50 <= st.lockstep_steps <= n - 1
    fr = st.frames
    assert fr.bad_crc >= n // 5 - 1 and fr.unknown_id >= n // 5 - 1 and fr.truncated >= n // 5 - 1
    assert fr.garbage_bytes > 0
    assert rig.backend.actuator_command().time_usec == 1_000_000


def test_battery_status_reaches_udp_with_the_pack_values():
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(5.0)
    rig = Rig(1.0, battery=True, battery_port=udp.getsockname()[1], battery_local_port=0, battery_link=False)
    si = rig.standin()
    si.start()
    rig.join()
    si.join()
    parser = new_link(255, 0)
    msgs = []
    udp.setblocking(False)
    while True:
        try:
            data = udp.recv(4096)
        except BlockingIOError:
            break
        msgs += [m for m in parser.parse_buffer(data) or [] if m.get_type() == "BATTERY_STATUS"]
    udp.close()
    assert len(msgs) == 11 == rig.backend.stats.battery_status_sent  # 10 Hz monitor over [4 ms, 1 s]
    truth = rig.sim.truth()
    last = msgs[-1]
    hdr = last.get_header()
    assert (hdr.srcSystem, hdr.srcComponent) == (1, MAV_COMP_ID_BATTERY)  # PX4 sysid, separate compid
    cells = [v for v in last.voltages if v != 65535]
    assert len(cells) == truth.battery_cells_series == 3
    assert sum(cells) / 1000.0 == pytest.approx(truth.battery_voltage_v, abs=0.05)
    assert last.current_battery / 100.0 == pytest.approx(truth.battery_current_a, abs=0.25)
    assert last.battery_remaining == 100 and 0 <= last.current_consumed < 5
    # PX4 v1.16 reads this cdegC field as degC (its streamed value was -121 degC for 2500 cdegC)
    assert last.temperature == 25


def test_instance_numbering_matches_px4_minus_i():
    inst = px4_instance()
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        udp.bind(("127.0.0.1", 14280 + inst))
    except OSError:
        pytest.skip(f"UDP {14280 + inst} in use")
    try:
        # the battery on the payload link itself (its own link needs a PX4 shell: test_px4_payload_link)
        rig = Rig(0.2, instance=inst, port=None, battery=True, battery_link=False)
    except OSError:
        udp.close()
        pytest.skip(f"TCP {4560 + inst} in use")
    assert rig.port == 4560 + inst
    si = rig.standin()
    si.start()
    rig.join()
    si.join()
    udp.settimeout(10)
    data, sender = udp.recvfrom(4096)
    udp.close()
    m = new_link(255, 0).parse_buffer(data)[0]
    assert m.get_type() == "BATTERY_STATUS" and m.get_srcSystem() == 1 + inst
    assert sender == ("127.0.0.1", 14030 + inst)  # PX4's payload link -o port: the partner it expects


def _start_px4_run(cmd: list[str], tmp_path: Path, ports: list[int]) -> tuple[subprocess.Popen, Path]:
    """Start ``sitl run --autopilot px4 ...`` (stderr to a file) and return once it listens on each
    of ``ports`` (its "waiting for PX4 on tcp://..." lines): the stand-ins' 10 s of connect retries
    then start at a listening simulator, not during a start-up that a loaded machine makes slow."""
    err = tmp_path / "stderr.txt"
    with err.open("w") as ef:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=ef, text=True)
    deadline = time.monotonic() + 120.0
    while True:
        text = err.read_text(errors="replace")
        if all(f"waiting for PX4 on tcp://127.0.0.1:{p}" in text for p in ports):
            return proc, err
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"sitl did not listen on {ports} (exit {proc.poll()}):\n{text}")
        time.sleep(0.05)


def test_cli_run_autopilot_px4(tmp_path):
    """`sitl run --autopilot px4 --instance N` end to end, PX4 stand-in on 4560 + N."""
    inst = px4_instance()
    cmd = [sys.executable, "-m", "sitl", "run", "--autopilot", "px4", "--instance", str(inst)]
    proc, err_path = _start_px4_run(cmd + ["--duration", "0.5", "--no-px4-battery", "--quiet"],
                                    tmp_path, [4560 + inst])  # fmt: skip
    try:
        si = Px4StandIn("127.0.0.1", 4560 + inst, controls=armed([0.2] * 4))
        si.run()  # returns when the simulator closes the link
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    err = err_path.read_text()
    assert proc.returncode == 0, err
    assert f"waiting for PX4 on tcp://127.0.0.1:{4560 + inst}" in err and f"bin/px4 -i {inst}" in err
    assert "sim time      0.500 s" in out
    assert len(si.log.sensors) == 125 and si.log.sensors[-1].time_usec == 500_000


def test_sockets_open_in_start_and_reset_drops_the_peer():
    cfg = Px4Config(port=0, battery=True, battery_port=9, battery_local_port=0, battery_link_local_port=0)
    backend = Px4Backend(cfg, log=lambda _s: None)
    assert backend._listener is None and backend.payload is None  # nothing opened in __init__
    backend.start()
    try:
        sim = Simulation(ground_scenario(1.0))
        tick = backend_task(backend, sim)
        si = Px4StandIn(*backend.address, controls=armed([0.4] * 4)).start()
        # free-run at real time until the stand-in's first answer turns lockstep on: it answers from
        # its own thread, so a fixed 10 ticks (40 ms) was a race on a loaded machine
        deadline = time.monotonic() + 10.0
        while not backend._lockstep and time.monotonic() < deadline:
            tick(sim.time_us)
            sim.step(4)
        for _ in range(2):  # in lockstep: each tick waits for its answer
            tick(sim.time_us)
            sim.step(4)
        assert backend._lockstep and sim.armed
        backend.reset()
        si.join()  # the stand-in saw the connection close
        cmd = backend.actuator_command()
        assert cmd.mode == 0 and not any(cmd.controls) and not backend._lockstep
        si2 = Px4StandIn(*backend.address).start()
        t_before = sim.time_us
        for _ in range(5):
            tick(sim.time_us)
            sim.step(4)
        # the stand-in reads on its own thread: wait (bounded) until it has parsed the first sensor
        deadline = time.monotonic() + 10.0
        while not si2.log.sensors and time.monotonic() < deadline:
            time.sleep(0.005)
        assert si2.log.sensors[0].time_usec == t_before and backend.stats.connections == 2
    finally:
        backend.stop()
    si2.join()


def test_tlog_records_every_frame_in_and_out(tmp_path):
    from pymavlink import mavutil

    from bridges.logs.tlog import TlogWriter

    path = tmp_path / "px4.tlog"
    tlog = TlogWriter(path)
    rig = Rig(0.2)
    rig.backend.tlog = tlog
    si = rig.standin()
    si.start()
    rig.join()
    si.join()
    tlog.close()
    mlog = mavutil.mavlink_connection(str(path))
    kinds: dict[str, int] = {}
    while (m := mlog.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds["HIL_SENSOR"] == 50 and kinds["HIL_ACTUATOR_CONTROLS"] == 50
    assert kinds["HEARTBEAT"] == 2 and kinds["COMMAND_LONG"] == 1 and kinds["COMMAND_ACK"] == 1


def test_actuator_time_not_echoing_sensor_time_falls_back_to_message_order():
    """A PX4 whose actuator time_usec lags the sensor time must not deadlock the lockstep."""
    rig = Rig(0.5, answer_grace_s=0.1)
    si = rig.standin(answer_time=lambda t: t - 1000)
    si.start()
    rig.join()
    si.join()
    assert len(si.log.sensors) == 125 and si.log.answers == 125
    assert rig.backend._count_mode and any("lockstep by message order" in ln for ln in rig.lines)


@pytest.mark.parametrize("speed", [None, 4.0])
def test_cli_paces_at_real_time_by_default_and_prints_the_px4_speed_factor(speed, tmp_path):
    """Unpaced lockstep runs far ahead of PX4's wall-clock link timeouts: `sitl run --autopilot px4`
    runs at real time by default (as Gazebo), and `--speed-factor F` at F x with the matching
    PX4_SIM_SPEED_FACTOR=F in the start line. Only upper bounds on the rate (a loaded machine is
    slower, never faster)."""
    import re

    inst = px4_instance()
    cmd = [sys.executable, "-m", "sitl", "run", "--autopilot", "px4", "--instance", str(inst)]
    cmd += ["--duration", "1.0", "--no-px4-battery", "--quiet"]
    if speed is not None:
        cmd += ["--speed-factor", f"{speed:g}"]
    proc, err_path = _start_px4_run(cmd, tmp_path, [4560 + inst])
    try:
        si = Px4StandIn("127.0.0.1", 4560 + inst, controls=armed([0.2] * 4))
        si.run()
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    err = err_path.read_text()
    assert proc.returncode == 0, err
    assert len(si.log.sensors) == 250
    rtf = float(re.search(r"real-time factor\s+([0-9.]+)x", out).group(1))
    assert rtf <= (speed or 1.0) * 1.1, out
    if speed is None:
        assert "lockstep at 1x real time" in err and "PX4_SIM_SPEED_FACTOR" not in err
    else:
        assert f"PX4_SIM_SPEED_FACTOR={speed:g} bin/px4 -i {inst}" in err


def test_cli_vehicles_n_serves_one_px4_per_instance(tmp_path):
    """`sitl run --autopilot px4 --vehicles 2 --instance K`: TCP servers 4560+K and 4560+K+1, one
    lockstep vehicle each, each with the start line for its `bin/px4 -i`."""
    inst = px4_instance(2)
    cmd = [sys.executable, "-m", "sitl", "run", "--autopilot", "px4", "--vehicles", "2"]
    cmd += ["--instance", str(inst)]
    cmd += ["--duration", "0.5", "--no-px4-battery", "--quiet", "--speed-factor", "5"]
    proc, err_path = _start_px4_run(cmd, tmp_path, [4560 + inst, 4560 + inst + 1])
    try:
        stand_ins = [Px4StandIn("127.0.0.1", 4560 + inst + i, controls=armed([0.2] * 4)) for i in range(2)]
        for si in stand_ins:
            si.start()
        for si in stand_ins:
            si.join(60)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    err = err_path.read_text()
    assert proc.returncode == 0, err
    for i, si in enumerate(stand_ins):
        assert f"waiting for PX4 on tcp://127.0.0.1:{4560 + inst + i}" in err
        assert f"bin/px4 -i {inst + i}" in err
        assert len(si.log.sensors) == 125 and si.log.sensors[-1].time_usec == 500_000
        assert si.log.answers == 125
