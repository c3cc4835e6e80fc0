"""Telemetry taps with the PX4 backend (issue 5 item 5): CAN, the columnar log and rerun in lockstep.

A pymavlink PX4 stand-in (bridges/px4/standin.py) flies a short lockstep run through
``run_scenario(backend=Px4Backend)`` with a DroneCAN node on a fresh virtual bus, a CSV log and a
rerun recording. A second dronecan node on the bus decodes BatteryInfo and esc.Status matching the
simulated pack; every tap fired at its own rate in simulation time (the PX4 bridge drives the
stepping); the log carries the bridge's flight state (armed from PX4's actuator message) and its
events; and no tap sampled the sensors (the bridge senses once per tick, in its compiled framer:
the ``*_new`` flags are per sample, so a second sampler would steal GPS fixes and BATTERY_STATUS
from PX4).
"""

from __future__ import annotations

import threading
import time
import uuid

import pytest

dronecan = pytest.importorskip("dronecan")
pytest.importorskip("can")
pytest.importorskip("rerun")

from can_util import Listener  # noqa: E402

from bridges.can import DroneCanNode  # noqa: E402
from bridges.logs.columnar import events_path, read_log  # noqa: E402
from bridges.px4 import Px4Backend, Px4Config  # noqa: E402
from bridges.px4.standin import MODE_ARMED, Px4StandIn  # noqa: E402
from bridges.rerun import RerunRecorder, recording_summary  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

DURATION_S = 1.0
HOVERISH = 0.55  # motor command of the stand-in (armed): the rotors spin, the pack delivers current


def test_taps_in_px4_lockstep(tmp_path, monkeypatch):
    channel = f"px4-{uuid.uuid4().hex[:8]}"
    listener = Listener(channel)
    node = DroneCanNode(f"virtual:{channel}", node_id=33)
    rec = RerunRecorder(tmp_path / "px4.rrd", rate_hz=50)
    backend = Px4Backend(Px4Config(port=0, battery=False), log=lambda _line: None)
    samples = {"n": 0, "bridge": 0}
    from bridges.px4.sensor_frames import SensorFramer
    from sitl.simulation import Simulation

    real_sample, real_frame = Simulation.sample_sensors, SensorFramer.frame

    def counted(self):
        samples["n"] += 1
        return real_sample(self)

    def counted_frame(self, *args):  # the bridge senses in its compiled framer
        samples["bridge"] += 1
        return real_frame(self, *args)

    monkeypatch.setattr(Simulation, "sample_sensors", counted)
    monkeypatch.setattr(SensorFramer, "frame", counted_frame)
    box: dict = {}

    def standin_when_listening() -> None:
        while backend._listener is None:  # run_scenario calls start()
            time.sleep(0.001)
        box["si"] = si = Px4StandIn(
            *backend.address, controls=lambda _t: ([HOVERISH] * 4 + [0.0] * 12, MODE_ARMED)
        )
        si.run()

    t = threading.Thread(target=standin_when_listening, daemon=True)
    t.start()
    sc = load_scenario(
        "hover",
        {"duration": DURATION_S, "initial.position_ned_m": [0.0, 0.0, 0.0], "initial.on_ground": True},
    )
    log_path = tmp_path / "px4.csv"
    res = run_scenario(sc, log_path=log_path, progress=False, taps=[node, rec], backend=backend)
    t.join(10)
    assert not res.interrupted and res.summary["sim_time_s"] == pytest.approx(DURATION_S)
    assert backend.stats.lockstep_steps > 200  # the bridge stepped the physics in lockstep
    # taps fire at their own rates in sim time, t = 0 included; nobody but the bridge sampled
    n50 = round(50 * DURATION_S) + 1
    assert samples["n"] == 0
    assert samples["bridge"] == backend.stats.hil_sensor_sent == round(250 * DURATION_S)
    assert rec.samples == n50
    assert res.log_rows == round(sc.log.rate_hz * DURATION_S) + 1
    listener.close(expect_esc=4 * n50, expect_bat=round(10 * DURATION_S) + 1)
    esc = [e.message for e in listener.got["esc"]]
    bat = [e.message for e in listener.got["bat"]]
    assert node.stats["dropped"] == 0 and node.stats["bus_errors"] == 0
    assert len(esc) == 4 * n50 and sorted({e.esc_index for e in esc}) == [0, 1, 2, 3]
    assert len(bat) == round(10 * DURATION_S) + 1
    last = bat[-1]
    d = read_log(log_path)
    assert last.voltage == pytest.approx(d["bus_voltage_v"][-1], rel=5e-3)
    assert last.current == pytest.approx(d["battery_current_a"][-1], rel=5e-3)
    assert last.current > 1.0  # PX4's command spins the rotors: the pack delivers current
    assert last.state_of_charge_pct == round(100 * res.summary["final_soc"])
    assert max(e.rpm for e in esc[-4:]) > 1000
    # the bridge's flight state and events in the log and the recording
    assert d["armed"][-1] == 1.0 and d["mode"][-1] == "px4 lockstep"
    events = events_path(log_path).read_text()
    assert "PX4 connected" in events and "lockstep on" in events
    s = recording_summary(tmp_path / "px4.rrd")
    assert s["/battery/voltage"]["sim_time"] == n50
    assert s["/autopilot/armed"]["sim_time"] >= 1 and s["/events"]["sim_time"] >= 2
