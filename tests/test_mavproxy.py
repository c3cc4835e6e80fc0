"""MAVProxy (PyPI ``mavproxy``) as a process against the SITL (x5 real time, non-default port).

MAVProxy reads its commands from stdin (with ``--daemon`` / ``--non-interactive`` it reads none,
so the test keeps the interactive shell and writes to a pipe); every step waits for MAVProxy's own
output and checks the vehicle side (``ServedVehicle``): the full parameter list arrives, ``wp load``
of a ``QGC WPL 110`` file, ``arm throttle``, ``takeoff 10`` (p7 = 10 m relative), ``wp set`` +
``long DO_SET_MODE 1 4 4`` (mission), ``long DO_SET_MODE 1 4 3`` (Hold), ``long DO_SET_MODE 1 4 6``
(land) and the disarm after landing. ``mode MISSION`` is MAVProxy 1.8.75's known PX4 bug
(reference D): the error is checked, so the test notices when a MAVProxy release fixes it.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl.run_loop import ServedVehicle

pytest.importorskip("MAVProxy")
MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
if MAVPROXY is None:
    pytest.skip("mavproxy.py not found", allow_module_level=True)

SPEEDUP = 5.0
WAYPOINTS = Path(__file__).resolve().parents[1] / "examples" / "square.waypoints"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavProxy:
    """A MAVProxy process: ``send`` a command line, ``expect`` a regex in its output (from a cursor)."""

    def __init__(self, port: int, state_dir: Path) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        cmd = [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={state_dir}"]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            bufsize=1, env=env, cwd=state_dir,
        )  # fmt: skip
        self.lines: list[str] = []
        self.stamps: list[float] = []
        self.t0 = time.monotonic()
        self._cv = threading.Condition()
        self._reader = threading.Thread(target=self._read, name="mavproxy-stdout", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cv:
                self.lines.append(line.rstrip("\n"))
                self.stamps.append(time.monotonic())
                self._cv.notify_all()
        with self._cv:
            self._cv.notify_all()

    def mark(self) -> int:
        with self._cv:
            return len(self.lines)

    def send(self, line: str) -> int:
        """Write one command; returns the output cursor from just before it."""
        start = self.mark()
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return start

    def expect(self, pattern: str, start: int = 0, timeout: float = 30.0) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        i = start
        with self._cv:
            while True:
                while i < len(self.lines):
                    m = rx.search(self.lines[i])
                    if m:
                        return m
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    tail = "\n".join(self.lines[-40:])
                    raise AssertionError(f"MAVProxy never printed /{pattern}/ in {timeout:g} s:\n{tail}")
                self._cv.wait(min(left, 0.5))

    def close(self) -> str:
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()  # EOF ends MAVProxy's input loop (there is no "exit" command)
                self.proc.wait(timeout=15)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._reader.join(timeout=5)
        return "\n".join(f"{t - self.t0:7.2f} {ln}" for t, ln in zip(self.stamps, self.lines, strict=True))


def until(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def alt_m(v: ServedVehicle) -> float:
    return float(-v.sim.truth().position_ned_m[2])


def mode(v: ServedVehicle) -> tuple[int, int]:
    s = v.autopilot.status
    return int(s.main_mode), int(s.sub_mode)


@pytest.mark.timeout(240)
def test_mavproxy_params_wp_load_arm_takeoff_modes_land(tmp_path):
    port = free_udp_port()
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=SPEEDUP) as v:
        mp = MavProxy(port, tmp_path)
        try:
            mp.expect(r"Detected vehicle 1:1", timeout=60)
            n = int(mp.expect(r"Received (\d+) parameters", timeout=90).group(1))
            assert n == len(v.autopilot.params)
            saved = mp.expect(r"Saved (\d+) parameters to (\S+)")
            assert int(saved.group(1)) == n
            assert "MIS_TAKEOFF_ALT" in Path(saved.group(2)).read_text()

            at = mp.send(f"wp load {WAYPOINTS}")
            mp.expect(r"Loaded 6 waypoints from", at)
            mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", at)
            mission = v.autopilot.mission  # MAVProxy uploads line 0 (home) too: ArduPilot's convention
            assert [int(it.command) for it in mission] == [16, 22, 16, 16, 16, 20]
            assert round(mission[2].x) == 473981920 and mission[2].frame == 6 and mission[2].z == 10.0

            at = mp.send("mode MISSION")  # MAVProxy 1.8.75 + PX4 heartbeat: px4_map tuple bug
            mp.expect(r"ERROR in command \['MISSION'\]: required argument is not a float", at)
            assert mode(v) == (4, 3) and not v.autopilot.armed

            until(lambda: v.autopilot.status.gps_fix_type >= 3 and v.endpoint.home() is not None, 60,
                  "GPS fix and an estimator origin")  # fmt: skip
            at = mp.send("arm throttle")
            mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", at)
            mp.expect(r"^ARMED", at)
            assert v.autopilot.armed

            at = mp.send("takeoff 10")
            mp.expect(r"NAV_TAKEOFF: ACCEPTED", at)
            until(lambda: alt_m(v) > 3.0, 60, "altitude > 3 m")
            until(lambda: mode(v) == (4, 3) and alt_m(v) > 9.0, 60, "takeoff complete (Hold at 10 m)")
            assert alt_m(v) < 12.0  # p7 = 10 m above home, not AMSL
            mp.expect(r"^LOITER>|Mode LOITER", at)

            at = mp.send("wp set 2")  # skip MAVProxy's home item and the takeoff item
            until(lambda: v.autopilot.status.mission_seq == 2, 20, "mission current 2")
            at = mp.send("long DO_SET_MODE 1 4 4")
            mp.expect(r"DO_SET_MODE: ACCEPTED", at)
            until(lambda: mode(v) == (4, 4), 10, "mode MISSION")
            mp.expect(r"^MISSION>|Mode MISSION", at)
            until(lambda: v.autopilot.status.mission_seq >= 3, 90, "waypoint 2 reached")

            at = mp.send("long DO_SET_MODE 1 4 3")
            mp.expect(r"DO_SET_MODE: ACCEPTED", at)
            until(lambda: mode(v) == (4, 3), 10, "mode Hold")
            mp.expect(r"^LOITER>|Mode LOITER", at)
            seq = v.autopilot.status.mission_seq
            t0 = v.sim.time_us
            until(lambda: v.sim.time_us - t0 > 3_000_000, 30, "3 s of simulated Hold")
            assert mode(v) == (4, 3) and v.autopilot.status.mission_seq == seq  # holding, not flying on

            at = mp.send("long DO_SET_MODE 1 4 6")
            mp.expect(r"DO_SET_MODE: ACCEPTED", at)
            until(lambda: not v.autopilot.armed, 120, "landed and disarmed")
            mp.expect(r"DISARMED", at)
            assert alt_m(v) < 0.5
        finally:
            out = mp.close()
    assert v.error is None, v.error
    print(out)
    assert "Traceback" not in out, out
    assert "FTP: request timed out" not in out  # MAVLink FTP is NAKed at once (parameter list instead)
    assert v.endpoint.stats.counters.get("ftp_nak", 0) >= 1
