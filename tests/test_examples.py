"""The MAVSDK example scripts of ``examples/`` run unchanged (except the URL) against the simulator.

Each script runs as a subprocess on free, non-default ports at x8 real time: the classic-API mission
against a ``sitl run --serve`` subprocess (the way a user runs it), the native-API mission and the
takeoff-and-land script against a :class:`ServedVehicle` in this process. A script passes when it
exits 0 and the vehicle side shows the flight: it climbed, it is back on the ground, disarmed.
``examples/square.waypoints`` is checked as a mission file (``sitl run --mission`` / ``sitl fly``).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from bridges.mavlink.mission_files import load_mission
from sitl.run_loop import ServedVehicle, ground_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SPEEDUP = 8
# the missions fly at 25 m and return to launch after the last waypoint: at 25 m, not after PX4's
# climb to 60 m (35 m up and down again: ~40 s of the flight, nothing the examples look at)
RTL_AT_MISSION_ALT = {"params.RTL_RETURN_ALT": 25.0}
SCRIPT_TIMEOUT_S = 150


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_example(name: str, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(EXAMPLES / name), *args, "--timeout", str(SCRIPT_TIMEOUT_S - 20)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=SCRIPT_TIMEOUT_S, cwd=EXAMPLES)
    assert p.returncode == 0, f"{name}: exit {p.returncode}\nstdout:\n{p.stdout}\nstderr:\n{p.stderr[-3000:]}"
    return p


def needs(module: str) -> None:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed")


def assert_flown_and_landed(summary: dict, min_alt_m: float) -> None:
    assert summary["max_altitude_m"] > min_alt_m
    assert abs(summary["final_altitude_m"]) < 0.5


@pytest.mark.long
@pytest.mark.timeout(240)
def test_classic_mission_example_against_sitl_run_serve():
    needs("mavsdk_grpc")
    port, grpc = free_port(), free_port(socket.SOCK_STREAM)
    exe = shutil.which("sitl", path=str(Path(sys.executable).parent))
    sitl = [exe] if exe else [sys.executable, "-m", "sitl.cli"]
    url = f"udpout://127.0.0.1:{port}"
    sitl += ["run", "--serve", "--speedup", str(SPEEDUP), "--quiet", "--mavlink", url]
    sitl += [f"--set={k}={v:g}" for k, v in RTL_AT_MISSION_ALT.items()]

    def sigint_default() -> None:  # Ctrl-C ends `sitl run` with its summary: SIGINT must not be ignored
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    srv = subprocess.Popen(sitl, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           cwd=EXAMPLES.parent, preexec_fn=sigint_default)  # fmt: skip
    try:
        p = run_example("mavsdk_mission.py", f"udpin://127.0.0.1:{port}", "--grpc-port", str(grpc))
    finally:
        srv.send_signal(signal.SIGINT)
        try:
            out, err = srv.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            srv.kill()
            out, err = srv.communicate(timeout=10)
    assert "Mission progress: 3/3" in p.stdout and "-- Landed" in p.stdout
    m = re.search(r"max altitude ([\d.]+) m\s+final altitude (-?[\d.]+) m", out)
    assert m, f"no flight summary from sitl run:\n{out}\n{err[-2000:]}"
    assert_flown_and_landed({"max_altitude_m": float(m[1]), "final_altitude_m": float(m[2])}, 20.0)
    assert srv.returncode == 130  # interrupted, as after Ctrl-C


@pytest.mark.timeout(240)
def test_native_mission_example():
    needs("mavsdk")
    port = free_port()
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=SPEEDUP,
                       scenario=ground_scenario(overrides=RTL_AT_MISSION_ALT)) as v:  # fmt: skip
        p = run_example("mavsdk_native_mission.py", f"udpin://127.0.0.1:{port}")
        summary = v.sim.summary()
        armed = v.autopilot.armed
        mission = [int(it.command) for it in v.autopilot.mission]
    assert v.error is None, v.error
    assert "Mission progress: 3/3" in p.stdout and "Landed and disarmed" in p.stdout
    assert mission == [16, 178] * 3 + [20]  # WP + speed (10 m/s) x 3, RTL after the mission
    assert_flown_and_landed(summary, 20.0)
    assert not armed


@pytest.mark.timeout(240)
def test_takeoff_land_example():
    needs("mavsdk_grpc")
    port, grpc = free_port(), free_port(socket.SOCK_STREAM)
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=SPEEDUP) as v:
        p = run_example("mavsdk_takeoff_land.py", f"udpin://127.0.0.1:{port}", "--grpc-port", str(grpc),
                        "--altitude", "5", "--hover", "3")  # fmt: skip
        summary = v.sim.summary()
        t_land = v.sim.time_us
        takeoff_alt = v.autopilot.params.get("MIS_TAKEOFF_ALT")
    assert v.error is None, v.error
    assert "-- Taking off to 5.0 m" in p.stdout and "-- Landed" in p.stdout
    assert takeoff_alt == 5.0
    assert_flown_and_landed(summary, 4.0)
    assert summary["max_altitude_m"] < 7.0
    assert t_land > 3e6


def test_waypoint_file_example():
    items = load_mission(EXAMPLES / "square.waypoints")
    assert [it["command"] for it in items] == [22, 16, 16, 16, 20]  # line 0 (home) skipped
    # positions relative to home (frame 3 -> 6); RTL has none: MAV_FRAME_MISSION, as QGC uploads it to PX4
    assert [it["frame"] for it in items] == [6, 6, 6, 6, 2]
    assert os.access(EXAMPLES / "mavsdk_mission.py", os.R_OK)
