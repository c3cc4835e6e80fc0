"""`sitl endurance`: battery failsafe flight report, reproducibility and the requirement exits."""

from __future__ import annotations

import json

from sitl.cli import main
from sitl.endurance import check_requirements, run_endurance
from sitl.scenario import load_scenario

SHORT = {"powertrain.initial_soc": 0.25}  # ~60 s of hover down to the low threshold


def test_endurance_is_reproducible_and_reports_the_failsafe_landing():
    a = run_endurance(load_scenario("endurance", SHORT))
    b = run_endurance(load_scenario("endurance", SHORT))
    assert a.to_json() == b.to_json()
    assert a.end_reason == "landed and disarmed"
    assert a.threshold_times_s["low"] is not None and a.threshold_times_s["critical"] is None
    assert a.takeoff_time_s < a.threshold_times_s["low"] < a.touchdown_time_s
    assert (
        a.flight_time_s == a.touchdown_time_s - a.takeoff_time_s
        or abs(a.flight_time_s - (a.touchdown_time_s - a.takeoff_time_s)) < 1e-6
    )
    # low = 15 % of the charge left before the cut-off at hover (BAT_V_EMPTY under load, ~6 % true)
    assert 0.16 < a.soc_at_touchdown < 0.24
    assert a.altitude_lost_time_s is None
    assert a.energy_battery_j > a.energy_motors_j > 0.0
    assert 8.0 < a.min_voltage_v < 12.6
    c = run_endurance(load_scenario("endurance", {**SHORT, "seed": 2}))
    assert c.to_json() != a.to_json()  # the seed matters (sensor noise)


def test_endurance_cli_json_and_requirements(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(
        '[scenario]\nname = "short"\nairframe = "iris"\nfidelity = 4\nduration_s = 600.0\n'
        '[initial]\nposition_ned_m = [0.0, 0.0, 0.0]\n[input]\nmode = "none"\narmed = false\n'
        "[powertrain]\ninitial_soc = 0.25\n[autopilot]\ntakeoff_s = 1.0\ntakeoff_alt_m = 5.0\n"
    )
    out = tmp_path / "e.json"
    rc = main(["endurance", str(path), "--json", str(out), "--require-flight-time", "10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and "flight time" in err[0] and "< required 10.0 min (short by" in err[0]
    data = json.loads(out.read_text())
    assert data["end_reason"] == "landed and disarmed" and data["flight_time_s"] > 30.0
    rc = main(["endurance", str(path), "--require-flight-time", "0.5", "--require-landing-soc", "50"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "landing state of charge" in err[0]
    rc = main(["endurance", str(path), "--require-flight-time", "0.5", "--require-landing-soc", "5"])
    assert rc == 0


def test_requirement_without_touchdown_names_the_reason():
    res = run_endurance(load_scenario("endurance", {"duration": 10.0}))
    assert res.end_reason == "duration reached" and res.touchdown_time_s is None
    msg = check_requirements(res, None, 10.0)
    assert "no touchdown" in msg and "duration reached" in msg


def test_endurance_carries_the_payload():
    """The payload is on board (it was ignored: `sitl endurance --payload-kg` flew the bare vehicle).

    Over the same 12 s, holding 0.5 kg more (2.0 kg instead of 1.5 kg) takes more power: momentum
    theory at equal rotors puts hover power ~ weight^1.5, (2.0 / 1.5)^1.5 = 1.54; losses in the
    motors and the pack make it more, takeoff and the avionics loads (the same for both) less.
    """
    bare = run_endurance(load_scenario("endurance", {"duration": 12.0}))
    loaded = run_endurance(load_scenario("endurance", {"duration": 12.0, "payload.mass_kg": 0.5}))
    ratio = loaded.energy_battery_j / bare.energy_battery_j
    assert 1.3 < ratio < 1.8, ratio
    late = run_endurance(
        load_scenario("endurance", {"duration": 12.0, "payload.mass_kg": 0.5, "payload.attach_s": 30.0})
    )
    assert late.energy_battery_j == bare.energy_battery_j  # attached after the end: never carried
