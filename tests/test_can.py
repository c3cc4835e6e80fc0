"""DroneCAN: a second node on the same python-can virtual bus decodes what the simulator sends."""

from __future__ import annotations

import math
import uuid

import pytest

dronecan = pytest.importorskip("dronecan")
pytest.importorskip("can")

from can_util import Listener  # noqa: E402

from bridges.can import DroneCanNode, parse_bus  # noqa: E402
from bridges.can import node as can_node  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

F16_REL = 2.0**-10  # float16 has an 11-bit significand


def test_battery_and_esc_status_decode_and_match_the_simulation():
    channel = f"test-{uuid.uuid4().hex[:8]}"
    listener = Listener(channel)
    node = DroneCanNode(f"virtual:{channel}", node_id=42)
    sc = load_scenario("hover", {"duration": 1.0})
    res = run_scenario(sc, progress=False, taps=[node])
    sim_truth = res.summary
    n_ticks = 51
    listener.close(expect_esc=4 * n_ticks, expect_bat=11, expect_status=2)
    assert node.stats["dropped"] == 0 and node.stats["bus_errors"] == 0
    esc = listener.got["esc"]
    assert len(esc) == 4 * n_ticks
    assert {e.transfer.source_node_id for e in esc} == {42}
    assert sorted({e.message.esc_index for e in esc}) == [0, 1, 2, 3]
    bat = listener.got["bat"]
    assert len(bat) == 11  # 10 Hz over 1 s, t = 0 included
    assert len(listener.got["status"]) == 2  # 1 Hz: t = 0 and 1 s
    last = bat[-1].message
    # the last BatteryInfo was sent at t = 1.0 s, the end of the run
    assert last.voltage == pytest.approx(sim_truth["min_bus_voltage_v"], rel=5e-3)
    assert last.state_of_charge_pct == round(100 * sim_truth["final_soc"])
    assert last.temperature == pytest.approx(298.15, abs=0.2)
    e_last = [e.message for e in esc[-4:]]
    hover = e_last[0]
    assert hover.rpm > 1000 and 0 < hover.power_rating_pct <= 100
    assert all(math.isclose(e.voltage, last.voltage, rel_tol=F16_REL) for e in e_last)


def test_values_are_the_truth_within_float16(monkeypatch):
    channel = f"test-{uuid.uuid4().hex[:8]}"
    listener = Listener(channel)
    node = DroneCanNode(f"virtual:{channel}", node_id=7)
    seen = []

    def record(_t):  # the truth at each 10 Hz battery instant, after the node's own task ran
        t = node._sim.truth()
        seen.append(
            (
                t.battery_voltage_v,
                t.battery_current_a,
                t.esc_input_current_a.copy(),
                t.motor_speed_rad_s.copy(),
            )
        )

    sc = load_scenario("hover", {"duration": 0.5})
    run_scenario(sc, progress=False, taps=[node], extra_tasks=[(10, record)])
    listener.close(expect_esc=4 * 26, expect_bat=6, expect_status=1)
    bat = [e.message for e in listener.got["bat"]]
    assert len(bat) == len(seen) == 6
    for m, (v, i, _i_esc, _w) in zip(bat, seen, strict=True):
        assert m.voltage == pytest.approx(v, rel=F16_REL)
        assert m.current == pytest.approx(i, rel=F16_REL)
    esc_at_0 = sorted((e.message for e in listener.got["esc"][:4]), key=lambda m: m.esc_index)
    _v, _i, i_esc, w = seen[0]
    for k, m in enumerate(esc_at_0):
        assert m.current == pytest.approx(i_esc[k], rel=F16_REL)
        assert m.rpm == round(w[k] * 60 / (2 * math.pi))


def test_close_wakes_a_pausing_sender_and_delivers_everything(monkeypatch):
    # a duty cycle of 0.1 %: the sender pauses ~1000x its work after each snapshot (seconds);
    # close() must cut the pause short and drain, not shut the bus under a sleeping sender
    monkeypatch.setattr(can_node, "MAX_DUTY", 0.001)
    channel = f"test-{uuid.uuid4().hex[:8]}"
    listener = Listener(channel)
    node = DroneCanNode(f"virtual:{channel}", node_id=43)
    run_scenario(load_scenario("hover", {"duration": 0.2}), progress=False, taps=[node])
    listener.close(expect_esc=4 * 11)
    assert node.stats["dropped"] == 0 and node.stats["sent_snapshots"] == node.stats["queued"]
    assert len(listener.got["esc"]) == 4 * 11


def test_undrained_snapshots_are_counted_as_dropped(monkeypatch):
    # no time to drain at all: whatever the sender has not sent is counted, nothing lost silently
    monkeypatch.setattr(can_node, "DRAIN_TIMEOUT_S", 0.0)
    monkeypatch.setattr(can_node, "MAX_DUTY", 0.001)
    node = DroneCanNode(f"virtual:test-{uuid.uuid4().hex[:8]}", node_id=44)
    run_scenario(load_scenario("hover", {"duration": 0.5}), progress=False, taps=[node])
    s = node.stats
    assert s["queued"] == 26 + 6 + 1 and s["dropped"] > 0
    assert s["sent_snapshots"] + s["dropped"] == s["queued"] and s["bus_errors"] == 0


def test_absent_bus_is_reported_once_and_not_fatal(caplog):
    node = DroneCanNode("socketcan:nosuchcan0", node_id=5)
    res = run_scenario(load_scenario("hover", {"duration": 0.2}), progress=False, taps=[node])
    assert res.summary["sim_time_s"] == pytest.approx(0.2)
    assert node.stats["dropped"] > 0 and node.stats["sent_transfers"] == 0
    assert sum("cannot open bus" in r.message for r in caplog.records) == 1


def test_bus_spec():
    assert parse_bus("virtual") == ("virtual", "quadsitl")
    assert parse_bus("socketcan:vcan0") == ("socketcan", "vcan0")
    with pytest.raises(ValueError):
        parse_bus("usb:0")
    with pytest.raises(ValueError):
        DroneCanNode("virtual", node_id=0)
