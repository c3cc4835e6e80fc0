"""The rerun recording: entities and sample counts, read back with rerun's own RrdReader."""

from __future__ import annotations

import dataclasses

import pytest

pytest.importorskip("rerun")

from bridges.logs.columnar import FlightState  # noqa: E402
from bridges.rerun import RerunRecorder, recording_summary  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

SERIES = (
    "battery/voltage",
    "battery/current",
    "battery/soc",
    "motors/current",
    "motors/speed",
    "motors/thrust",
    "energy",
    "vehicle/position",
)


def test_recording_has_entities_and_samples(tmp_path):
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(path, rate_hz=50, flush_every=40)
    state = {"mode": "POSCTL"}

    def flight() -> FlightState:
        return FlightState(armed=True, mode=state["mode"], setpoint_ned_m=(0.0, 0.0, -10.0))

    sc = load_scenario("hover", {"duration": 2.0})
    run_scenario(sc, progress=False, taps=[rec], flight_state=flight)
    n = 2 * 50 + 1  # t = 0 .. 2 s inclusive
    assert rec.samples == n
    s = recording_summary(path)
    for entity in SERIES:
        assert s[f"/{entity}"].get("sim_time") == n, entity
        assert s[f"/{entity}"].get("static") == 1, entity  # the series names
    assert s["/world/vehicle"]["sim_time"] == n
    for k in range(4):
        assert s[f"/world/vehicle/rotor_{k}/blade"]["sim_time"] == n
        assert s[f"/world/vehicle/rotor_{k}/disc"]["static"] == 1
    assert s["/world/setpoint"]["sim_time"] == n
    for static in ("/world", "/world/ground", "/world/home", "/world/vehicle/body"):
        assert s[static]["static"] >= 1
    assert s["/autopilot/mode"]["sim_time"] == 1  # one StateChange: the mode never changed
    assert "/power/bus_ripple" not in s  # averaged converter: no ripple plot
    assert s["/world/trajectory"]["sim_time"] >= 2


def test_events_and_switched_ripple(tmp_path):
    path = tmp_path / "sw.rrd"
    rec = RerunRecorder(path, rate_hz=100)
    sc = load_scenario("hover", {"duration": 0.5})
    sc = dataclasses.replace(sc, powertrain=dataclasses.replace(sc.powertrain, converter="switched"))
    events = [(10, lambda t: rec.log_event(t, f"tick {t}", 6))]
    res = run_scenario(sc, progress=False, taps=[rec], extra_tasks=events)
    assert res.summary["sim_time_s"] == pytest.approx(0.5)
    s = recording_summary(path)
    assert s["/events"]["sim_time"] == rec.events == 6
    assert s["/power/bus_ripple"]["sim_time"] == 51
