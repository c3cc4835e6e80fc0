"""The lockstep link's frame encoder (bridges/px4/wire.py) gives pymavlink's bytes, record by record."""

from __future__ import annotations

import pytest

from bridges.mavlink.codec import encode, new_link
from bridges.px4.wire import WireEncoder
from sitl.messages import (
    BatteryStatus,
    HilActuatorControls,
    HilGps,
    HilSensor,
    build_hil_gps,
    build_hil_sensor,
    build_hil_state_quaternion,
)
from sitl.scenario import load_scenario
from sitl.simulation import Simulation


def _records():
    sim = Simulation(load_scenario("hover"))
    sim.step(20)
    s = sim.sample_sensors()
    return [
        build_hil_sensor(s),
        build_hil_gps(s) or HilGps(1, 3, 1, 2, 3, 80, 120, 0, 0, 0, 0, 0, 10, 0, 0),
        build_hil_state_quaternion(s),
        HilActuatorControls(123456, [0.5, -0.25, 1.0, 0.0] + [0.0] * 12, 129, 1),  # float[16] array
        BatteryStatus(0, 0, 1, 25, [4100, 4100, 4100] + [65535] * 7, 1500, 10, 5, 99),
        HilSensor(0, *([0.0] * 13), 0, 0),  # all zero: MAVLink 2 keeps one payload byte
    ]


@pytest.mark.parametrize("index", range(6))
def test_frames_are_pymavlinks_bytes(index):
    record = _records()[index]
    ours = WireEncoder(new_link(7, 200))
    ref = new_link(7, 200)
    for seq in (0, 1, 255):
        ours.link.seq = ref.seq = seq
        frame = ours.encode(record)
        assert frame == encode(ref, record)
        assert ours.link.seq == (seq + 1) % 256  # unlike msg.pack(link), it takes the next sequence
        msg = new_link(255, 0).parse_buffer(frame)[0]
        assert msg.get_type() != "BAD_DATA" and msg.get_srcSystem() == 7 and msg.get_seq() == seq
