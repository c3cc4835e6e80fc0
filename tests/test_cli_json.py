"""``--json``, ``--set`` / ``--airframe`` / ``--payload-kg`` and ``--log`` on ``sitl run`` (plain and served)
and ``sitl fly``: the machine-readable summary a CI job (and the pytest fixture) reads."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl.cli import main
from sitl.pytest_plugin import free_udp_ports

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "examples" / "square.waypoints"
SUMMARY_KEYS = {
    "sim_time_s", "energy_per_motor_j", "energy_motors_j", "energy_loads_j", "energy_battery_j",
    "min_bus_voltage_v", "final_soc", "max_altitude_m", "final_altitude_m", "impact_speed_m_s",
    "touchdowns", "battery_cut_off", "brownout_steps", "max_battery_temperature_c", "max_motor_temperature_c",
}  # fmt: skip


def _json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))  # strict JSON: no NaN/Infinity in it


def test_run_json_has_the_summary_keys_and_the_overrides_apply(tmp_path: Path, capsys) -> None:
    base, heavy = tmp_path / "base.json", tmp_path / "heavy.json"
    assert main(["run", "hover", "--duration", "0.5", "--quiet", "--json", str(base)]) == 0
    assert main(["run", "hover", "--duration", "0.5", "--quiet", "--json", str(heavy), "--payload-kg", "0.5",
                 "--set", "powertrain.battery=shepherd", "--set", "scenario.name=heavy"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "battery shepherd" in out and "scenario      heavy" in out
    a, b = _json(base), _json(heavy)
    for doc in (a, b):
        assert SUMMARY_KEYS <= set(doc) and {"wall_s", "real_time_factor", "interrupted"} <= set(doc)
        assert doc["interrupted"] is False and doc["sim_time_s"] == 0.5
    assert (a["scenario"], b["scenario"]) == ("hover", "heavy")
    assert b["energy_motors_j"] > a["energy_motors_j"] * 1.05  # carrying 0.5 kg more costs power
    assert (
        main(["run", "hover", "--duration", "0.2", "--quiet", "--airframe", "paper", "--json", str(base)])
        == 0
    )
    assert _json(base)["airframe"] == "paper"


def test_bad_set_is_refused_with_the_field(capsys) -> None:
    assert main(["run", "hover", "--quiet", "--set", "payload.mas_kg=1"]) == 2
    assert "unknown field 'payload.mas_kg' (did you mean: payload.mass_kg" in capsys.readouterr().err
    assert main(["run", "hover", "--quiet", "--set", "payload.mass_kg=-1"]) == 2
    assert "payload.mass_kg = -1" in capsys.readouterr().err
    assert main(["run", "hover", "--quiet", "--set", "payload"]) == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("served", [False, True], ids=["plain", "served"])
def test_run_json_and_log_on_ctrl_c(tmp_path: Path, served: bool) -> None:
    summary, log = tmp_path / "summary.json", tmp_path / "log.csv"
    cmd = [sys.executable, "-m", "sitl", "run", "hover", "--quiet", "--duration", "600", "--speedup", "1",
           "--json", str(summary), "--log", str(log), "--payload-kg", "0.3"]  # fmt: skip
    if served:
        cmd += ["--mavlink", f"udpin://127.0.0.1:{free_udp_ports(1)[0]}"]  # nobody needs to connect
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90.0
        rows = 0
        while rows < 3 and time.monotonic() < deadline and proc.poll() is None:  # flying: rows logged
            time.sleep(0.05)
            rows = len(log.read_text().splitlines()) if log.exists() else 0
        assert rows >= 3, "the run did not start logging within 90 s"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()[-2000:]
    doc = _json(summary)
    assert doc["interrupted"] is True and 0.0 < doc["sim_time_s"] < 600.0 and doc["wall_s"] > 0.0
    assert SUMMARY_KEYS <= set(doc) and doc["log"] == str(log)
    lines = log.read_text().splitlines()
    assert len(lines) - 1 == doc["log_rows"] >= rows - 1  # flushed at Ctrl-C, every row counted
    if served:
        assert "armed" in lines[0] and doc["flight_time_s"] == 0.0 and doc["landing_soc"] is None
    assert "(interrupted)" in out.decode()


def test_fly_json_reports_flight_time_and_landing_soc(tmp_path: Path, capsys) -> None:
    doc_path = tmp_path / "fly.json"
    rc = main(["fly", str(MISSION), "--json", str(doc_path), "--payload-kg", "0.5", "--seed", "2"])
    assert rc == 0
    doc = _json(doc_path)
    assert doc["interrupted"] is False and doc["seed"] == 2 and doc["mission"] == str(MISSION)
    assert doc["flight_end"] == "landed" and 0.0 < doc["flight_time_s"] < doc["sim_time_s"]
    assert 0.5 < doc["landing_soc"] < 1.0 and doc["impact_speed_m_s"] < 2.0
    assert any(text == "Landing detected" for _t, _sev, text in doc["events"])
