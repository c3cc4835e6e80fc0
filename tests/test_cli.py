"""The ``sitl`` command line (sitl/cli.py): validation errors, the scenario list, the run summary
and its columnar log."""

from __future__ import annotations

import csv
import re

import pytest

from bridges.logs.columnar import COLUMN_NAMES
from sitl.cli import main


def test_bad_field_exits_2_and_names_field_value_and_range(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[scenario]\nairframe = "iris"\nduration_s = 1.0\n\n[wind]\ngust_std_m_s = -1.5\n')
    code = main(["run", str(path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "wind.gust_std_m_s" in err
    assert "-1.5" in err
    assert "0 <= value <= 30" in err


def test_unknown_field_and_bad_type_are_named(tmp_path, capsys):
    path = tmp_path / "bad2.toml"
    path.write_text('[scenario]\nairframe = "iris"\nfidelity = 7\nsed = 3\n')
    code = main(["run", str(path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "scenario.fidelity" in err and "7" in err and "1 <= value <= 4" in err
    assert "scenario.sed" in err


def test_scenarios_lists_the_bundled_ones(capsys):
    assert main(["scenarios"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert {"hover", "drop", "paper_hover"} <= set(names)


def test_run_prints_summary_and_writes_the_documented_log(tmp_path, capsys):
    log = tmp_path / "run.csv"
    code = main(["run", "hover", "--duration", "2", "--quiet", "--log", str(log)])  # open loop: headless
    out = capsys.readouterr().out
    assert code == 0
    for label in (
        "sim time",
        "real-time factor",
        "energy",
        "min bus voltage",
        "final state of charge",
        "max altitude",
    ):
        assert label in out, f"summary lacks {label!r}:\n{out}"
    assert re.search(r"sim time\s+2\.000 s", out)
    soc_percent = float(re.search(r"final state of charge ([0-9.]+) %", out).group(1))
    with log.open() as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    assert tuple(header) == COLUMN_NAMES
    assert len(rows) >= 100  # 50 Hz for 2 s
    last = dict(zip(header, rows[-1], strict=True))
    assert float(last["time_s"]) == pytest.approx(2.0, abs=0.02)
    assert float(last["battery_soc"]) == pytest.approx(soc_percent / 100.0, abs=1e-3)
    assert float(last["battery_soc"]) < 1.0  # it drew charge


def test_served_hold_takes_off_holds_and_serves_mavlink(tmp_path, capsys):
    """`sitl run hold` flies its [autopilot] script with the embedded autopilot, served over MAVLink
    (here on a test port): it takes off to 5 m, holds, and prints the summary."""
    import json
    import socket

    from pymavlink import mavutil

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    out = tmp_path / "summary.json"
    try:
        code = main(["run", "hold", "--duration", "12", "--speedup", "20", "--quiet", "--json", str(out),
                     "--mavlink", f"udpout://127.0.0.1:{port}"])  # fmt: skip
        hb = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    finally:
        listener.close()
    assert code == 0
    summary = json.loads(out.read_text())
    assert summary["scenario"] == "hold"
    # holding at the takeoff altitude (5 m), not landed; the truth's altitude, so within the EKF's
    # height error (the baro bias wanders 0.5 m, 1 sigma)
    assert 4.0 < summary["max_altitude_m"] < 6.5
    assert 4.0 < summary["final_altitude_m"] < 6.0
    assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    printed = capsys.readouterr().out
    assert "scenario      hold" in printed and "max altitude" in printed


@pytest.mark.long
def test_headless_autopilot_run_ends_when_the_flight_is_over(tmp_path):
    """`sitl run endurance --no-serve`: the run ends once the vehicle has flown, landed and disarmed
    (the battery failsafe lands it near 885 s, before the pack's cut-off), not at the scenario's 3600 s
    cap."""
    import json

    out = tmp_path / "summary.json"
    assert main(["run", "endurance", "--no-serve", "--quiet", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert 800.0 < s["sim_time_s"] < 1000.0
    assert not s["battery_cut_off"]  # the failsafe landed it, the pack did not quit in the air
    assert s["final_altitude_m"] < 0.1 and s["max_altitude_m"] > 4.5
    assert s["touchdowns"] >= 1 and s["impact_speed_m_s"] < 2.0
