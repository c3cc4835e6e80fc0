"""The ``sitl`` pytest plugin (sitl/pytest_plugin.py), run on the current ``sitl run`` with pytester.

Each pytester test writes a user's test file, runs pytest on it in-process, and checks the outcome
and what the fixture left behind (process gone, log flushed, summary.json, report sections).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path
from types import SimpleNamespace

import pytest

from sitl.pytest_plugin import (
    SitlError,
    _read_json_summary,
    free_udp_ports,
    mavlink_args,
    parse_summary,
    run_flags,
    stop_process,
    summary_args,
)

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]


def _entry_point_installed() -> bool:
    eps = importlib.metadata.entry_points(group="pytest11")
    return any(ep.name == "sitl" and ep.value == "sitl.pytest_plugin" for ep in eps)


def _plugin_args() -> list[str]:
    """Load the plugin the way users get it (the entry point); by name only when not installed,
    so the behaviour tests still run (test_entry_point_is_declared_and_installed fails then)."""
    if _entry_point_installed() and not os.environ.get("PYTEST_DISABLE_PLUGIN_AUTOLOAD"):
        return []
    return ["-p", "sitl.pytest_plugin"]


def _run(pytester: pytest.Pytester, source: str, *args: str) -> pytest.RunResult:
    pytester.makepyfile(test_user=textwrap.dedent(source))
    return pytester.runpytest_inprocess(*_plugin_args(), "-p", "no:cacheprovider", *args)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose; Popen.wait() reaps the child, so this is a real process
    return True


# --- registration ---------------------------------------------------------------------------


def test_entry_point_is_declared_and_installed() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["project"]["entry-points"]["pytest11"] == {"sitl": "sitl.pytest_plugin"}
    assert _entry_point_installed(), "the pytest11 entry point is not installed: run `pip install -e .`"


# --- the fixture on the current `sitl run` ----------------------------------------------------

_PASSING = """
import json
from pathlib import Path

import pytest

FACTS = Path(__file__).parent / "facts.json"


@pytest.mark.sitl(scenario="hover", seed=3, duration=0.5, payload_kg=0.5, battery="thevenin", serve=False)
def test_flight(sitl):
    assert sitl.running or sitl.returncode == 0
    assert sitl.mavsdk_url == f"udpin://127.0.0.1:{sitl.mavsdk_port}"
    assert sitl.gcs_url == f"udpin://127.0.0.1:{sitl.gcs_port}"
    assert sitl.mavsdk_port != sitl.gcs_port
    r = sitl.result()
    assert r.returncode == 0 and not r.interrupted
    assert abs(r.sim_time_s - 0.5) < 1e-9
    assert 0.99 < r.final_soc <= 1.0
    assert r.min_bus_voltage_v > 10.0 and r.energy_battery_j > 0.0
    assert r.impact_speed_m_s is None
    assert r.report_path == sitl.log_dir / "report.html" and r.report_path.is_file()
    r.assert_requirements(landing_soc_pct=50.0, min_voltage_v=10.0)
    FACTS.write_text(json.dumps({"cmd": sitl.cmd, "log_dir": str(sitl.log_dir), "pid": sitl.pid,
                                 "report": str(r.report_path)}))  # fmt: skip


@pytest.mark.sitl(duration=0.2, serve=False)
def test_requirement_not_met(sitl):
    sitl.result().assert_requirements(landing_soc_pct=100.0)
"""


def test_fixture_flies_and_reads_the_summary(pytester: pytest.Pytester) -> None:
    result = _run(pytester, _PASSING)
    result.assert_outcomes(passed=1, failed=1)
    # the failure is the requirement's one line, with the numbers
    result.stdout.fnmatch_lines(
        [
            "E * AssertionError: requirement not met: landing state of charge * %"
            " < required 100.0* % (short by *"
        ]
    )
    facts = json.loads((pytester.path / "facts.json").read_text())
    cmd = facts["cmd"]
    assert cmd[1:4] == ["-m", "sitl", "run"] and "--quiet" in cmd
    assert cmd[cmd.index("--seed") + 1] == "3" and cmd[cmd.index("--duration") + 1] == "0.5"
    log_dir = Path(facts["log_dir"])
    scenario = tomllib.loads((log_dir / "scenario.toml").read_text())  # the overrides went in
    assert scenario["payload"]["mass_kg"] == 0.5
    assert scenario["powertrain"]["battery"] == "thevenin"
    rows = (log_dir / "log.csv").read_text().splitlines()
    assert len(rows) > 10  # header + 50 Hz for 0.5 s
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["sim_time_s"] == 0.5 and summary["interrupted"] is False
    assert not _alive(facts["pid"])
    # the HTML report, rewritten by assert_requirements with the limits the test asked for
    page = Path(facts["report"]).read_text(encoding="utf-8")
    assert 'data-verdict="pass"' in page and "PASS: all 3 requirements met" in page
    assert '<tr data-requirement="landing_soc" data-met="true">' in page and "&gt;= 50.0 %" in page
    assert 'data-plot="battery_voltage"' in page  # drawn from the fixture's log.csv


_FAILING = """
import json
import time
from pathlib import Path

import pytest

FACTS = Path(__file__).parent / "facts.json"


@pytest.mark.sitl(duration=600, speedup=1, serve=False)  # ten minutes at real time: flying at teardown
def test_fails_mid_flight(sitl):
    deadline = time.monotonic() + 60.0
    rows = 0
    while rows < 2 and time.monotonic() < deadline:  # header + the first row (flushed at once)
        time.sleep(0.05)
        rows = len(sitl.log_path.read_text().splitlines()) if sitl.log_path.exists() else 0
    FACTS.write_text(json.dumps({"pid": sitl.pid, "log_dir": str(sitl.log_dir), "rows": rows}))
    time.sleep(0.5)
    assert sitl.running
    assert False, "the user's check failed"
"""


def test_failing_test_stops_the_simulator_and_flushes_the_log(pytester: pytest.Pytester) -> None:
    t0 = time.monotonic()
    result = _run(pytester, _FAILING)
    result.assert_outcomes(failed=1)
    assert time.monotonic() - t0 < 120  # stopped by SIGINT, not run for its ten minutes
    result.stdout.fnmatch_lines(
        [
            "*the user's check failed*",
            "*Captured sitl teardown*",
            "command    * -m sitl run hover --quiet --log *log.csv --duration 600 --speedup 1*",
            "ended      interrupted (exit status 130)",
        ]
    )
    facts = json.loads((pytester.path / "facts.json").read_text())
    assert not _alive(facts["pid"])
    log_dir = Path(facts["log_dir"])
    assert facts["rows"] >= 2, "the simulator did not start flying within 60 s"
    rows = (log_dir / "log.csv").read_text().splitlines()
    # the log flushes every 200 rows; what came after the first row is there because SIGINT closed it
    assert len(rows) > facts["rows"], "the log was not flushed"
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0.0 < summary["sim_time_s"] < 60.0
    assert "(interrupted)" in (log_dir / "stdout.txt").read_text()


_OPTIONS = """
import pytest


@pytest.mark.sitl(serve=False)
def test_options(sitl):
    cmd = sitl.cmd
    assert cmd[cmd.index("--speedup") + 1] == "50.0"
    assert cmd[cmd.index("--seed") + 1] == "7"
    assert sitl.result().sim_time_s == pytest.approx(0.3)


@pytest.mark.sitl(seed=2, realtime=True, serve=False)
def test_marker_wins(sitl):
    cmd = sitl.cmd
    assert cmd[cmd.index("--seed") + 1] == "2"
    assert "--realtime" in cmd and "--speedup" not in cmd
    assert sitl.result().sim_time_s == pytest.approx(0.3)
"""


_SERVED = """
import pytest
from pymavlink import mavutil


@pytest.mark.sitl(speedup=2)
def test_served(sitl):
    assert sitl.mavlink_served
    cmd = " ".join(sitl.cmd)
    assert f"--mavlink udpout://127.0.0.1:{sitl.mavsdk_port}" in cmd
    assert f"--mavlink udpout://127.0.0.1:{sitl.gcs_port}" in cmd
    conn = mavutil.mavlink_connection(sitl.pymavlink_url, source_system=255)
    try:
        hb = conn.wait_heartbeat(timeout=60)  # the vehicle sends first, to this test's port
        assert hb is not None and conn.target_system == 1
        # The first heartbeat comes from the link's I/O thread as soon as the links open, before the
        # simulation has stepped: stopping on it can end the run at sim time 0 (the flaky failure
        # under load). A stream message stamped after t = 0 proves the physics is running.
        after_t0 = "ATTITUDE.time_boot_ms > 0"
        att = conn.recv_match(type="ATTITUDE", condition=after_t0, blocking=True, timeout=60)
        assert att is not None, "no ATTITUDE after t = 0 within 60 s"
    finally:
        conn.close()
    result = sitl.stop()
    assert result.source == "json"  # `sitl run --mavlink --json` wrote it, also on Ctrl-C
    assert result.interrupted and result.sim_time_s >= att.time_boot_ms / 1000.0 > 0.0
    assert result.impact_speed_m_s is None
"""


def test_fixture_serves_mavlink_on_its_own_ports(pytester: pytest.Pytester) -> None:
    if "--mavlink" not in run_flags():
        pytest.fail("`sitl run` has no --mavlink: the fixture cannot serve MAVLink")
    result = _run(pytester, _SERVED)
    result.assert_outcomes(passed=1)


def test_command_line_options_and_markers(pytester: pytest.Pytester) -> None:
    result = _run(pytester, _OPTIONS, "--sitl-speedup", "50", "--sitl-seed", "7", "--sitl-duration", "0.3")
    result.assert_outcomes(passed=2)


_BAD = """
import pytest


@pytest.mark.sitl(payload_kg=-1.0)
def test_bad_payload(sitl):
    pass


@pytest.mark.sitl(payload=1.0)
def test_unknown_keyword(sitl):
    pass
"""


def test_bad_settings_fail_the_setup_readably(pytester: pytest.Pytester) -> None:
    result = _run(pytester, _BAD)
    result.assert_outcomes(errors=2)
    result.stdout.fnmatch_lines(
        [
            "*payload.mass_kg = -1.0 is out of range*",
            "*@pytest.mark.sitl: unknown keyword(s) payload (known: scenario, seed*",
        ]
    )


# --- pieces -----------------------------------------------------------------------------------


def _fake_run(**summary: object) -> tuple[SimpleNamespace, SimpleNamespace]:
    base: dict[str, object] = {
        "sim_time_s": 12.5,
        "energy_per_motor_j": [1010.0, 1020.0, 1030.0, 1040.0],
        "energy_motors_j": 4100.0,
        "energy_loads_j": 120.0,
        "energy_battery_j": 4400.0,
        "min_bus_voltage_v": 11.234,
        "final_soc": 0.4567,
        "max_altitude_m": 10.5,
        "final_altitude_m": 0.0,
        "impact_speed_m_s": None,
        "touchdowns": 0,
        "battery_cut_off": False,
    }
    base.update(summary)
    scenario = SimpleNamespace(
        meta=SimpleNamespace(name="hover", airframe="iris", fidelity=4),
        powertrain=SimpleNamespace(motor="dc", battery=None, converter="averaged"),
    )
    result = SimpleNamespace(
        summary=base,
        wall_s=0.5,
        real_time_factor=25.0,
        interrupted=bool(summary.get("interrupted", False)),
        lateness_ms={},
        log_path=None,
        log_rows=0,
    )
    base.pop("interrupted", None)
    return scenario, result


def test_parse_summary_reads_what_the_cli_prints() -> None:
    """Contract with sitl.cli.format_summary: fails loudly when the printed summary changes."""
    from sitl.cli import format_summary

    scenario, result = _fake_run()
    s = parse_summary("some progress output\n" + format_summary(scenario, result) + "\n")
    assert s["scenario"] == "hover"
    assert s["sim_time_s"] == 12.5 and s["wall_s"] == 0.5 and s["real_time_factor"] == 25.0
    assert s["energy_motors_j"] == pytest.approx(4100.0)
    assert s["energy_per_motor_j"] == pytest.approx([1010.0, 1020.0, 1030.0, 1040.0])
    assert s["energy_loads_j"] == pytest.approx(120.0) and s["energy_battery_j"] == pytest.approx(4400.0)
    assert s["min_bus_voltage_v"] == pytest.approx(11.234)
    assert s["final_soc"] == pytest.approx(0.4567)
    assert s["max_altitude_m"] == 10.5 and s["final_altitude_m"] == 0.0
    assert s["impact_speed_m_s"] is None and s["battery_cut_off"] is False and s["interrupted"] is False

    scenario, result = _fake_run(impact_speed_m_s=4.25, touchdowns=1, battery_cut_off=True, interrupted=True)
    s = parse_summary(format_summary(scenario, result))
    assert s["impact_speed_m_s"] == pytest.approx(4.25)
    assert s["battery_cut_off"] is True and s["interrupted"] is True

    with pytest.raises(SitlError, match="no flight summary"):
        parse_summary("Traceback (most recent call last):\n  ...\nKeyboardInterrupt\n")


def test_json_summary_shapes(tmp_path: Path) -> None:
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"sim_time_s": 1.0, "final_soc": 0.5}))
    assert _read_json_summary(p) == {"sim_time_s": 1.0, "final_soc": 0.5}
    p.write_text(json.dumps({"wall_s": 2.0, "summary": {"sim_time_s": 1.0}}))
    assert _read_json_summary(p) == {"wall_s": 2.0, "sim_time_s": 1.0}
    p.write_text("{truncated")
    assert _read_json_summary(p) is None
    assert _read_json_summary(tmp_path / "missing.json") is None


def test_flags_go_in_only_when_sitl_run_has_them(tmp_path: Path) -> None:
    flags = run_flags()
    assert {"--seed", "--duration", "--speedup", "--realtime", "--log", "--quiet"} <= flags
    assert mavlink_args(frozenset(), 1, 2) == []
    assert mavlink_args(frozenset({"--mavlink"}), 1111, 2222) == [
        "--mavlink",
        "udpout://127.0.0.1:1111",
        "--mavlink",
        "udpout://127.0.0.1:2222",
    ]
    assert summary_args(frozenset(), tmp_path / "s.json") == []
    assert summary_args(frozenset({"--json"}), tmp_path / "s.json") == ["--json", str(tmp_path / "s.json")]


def test_free_udp_ports_are_distinct_and_bindable() -> None:
    import socket

    ports = free_udp_ports(3)
    assert len(set(ports)) == 3
    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", port))


def test_stop_process_interrupts_then_kills() -> None:
    # the polite child restores Python's Ctrl-C handler itself: under a background shell job
    # (a CI runner) SIGINT arrives ignored, exactly as `sitl` handles it in install_stop_signals()
    polite = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import signal, sys, time\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "print('ready', flush=True)\ntime.sleep(60)",
        ],
        stdout=subprocess.PIPE,
    )
    stubborn = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import signal, sys, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "print('ready', flush=True)\ntime.sleep(60)",
        ],
        stdout=subprocess.PIPE,
    )
    try:
        assert stubborn.stdout is not None and stubborn.stdout.readline() == b"ready\n"
        assert polite.stdout is not None and polite.stdout.readline() == b"ready\n"
        assert stop_process(polite, grace_s=10.0) == "interrupted"
        t0 = time.monotonic()
        assert stop_process(stubborn, grace_s=0.5) == "killed"
        assert time.monotonic() - t0 < 5.0
        assert stop_process(stubborn, grace_s=0.5) == "exited"
    finally:
        for p in (polite, stubborn):
            if p.poll() is None:
                p.kill()
                p.wait()
        for p in (polite, stubborn):
            if p.stdout is not None:
                p.stdout.close()
