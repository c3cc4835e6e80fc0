"""``sitl run`` served (issue 10): the default vehicle waits for its client, every tap works, bad
input is one line and exit 2, and the vehicle answers from its first heartbeat on.

Each test starts the real command in a subprocess on a free UDP port (never 14540/14550).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_util import free_udp_port, interrupt

ROOT = Path(__file__).resolve().parent.parent


def _sitl(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "sitl", *args], cwd=ROOT, env=env or dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def _stop(proc: subprocess.Popen[bytes]) -> tuple[int, str, str]:
    out, err = interrupt(proc, 60.0)
    return proc.returncode, out.decode(errors="replace"), err.decode(errors="replace")


def _listener(port: int):
    from pymavlink import mavutil

    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)


def _wait_sim_time(conn, t_s: float, timeout_s: float, proc) -> object:
    """The first ATTITUDE stamped at or after ``t_s`` of sim time (None on timeout or exit)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and proc.poll() is None:
        m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
        if m is not None and m.time_boot_ms >= t_s * 1000:
            return m
    return None


@pytest.mark.long
def test_bare_run_serves_the_vehicle_on_the_ground_until_stopped(tmp_path):
    """Bare `sitl run` (here --speedup 40 on a test port): after 120 s of sim time the vehicle is
    still served, on the ground, disarmed; Ctrl-C ends it with its summary (exit 130)."""
    port = free_udp_port()
    conn = _listener(port)
    out = tmp_path / "summary.json"
    proc = _sitl("run", "--speedup", "40", "--quiet", "--json", str(out), "--mavlink", f"udpout://127.0.0.1:{port}")
    try:
        late = _wait_sim_time(conn, 120.0, 300.0, proc)  # (a cold compile cache: minutes)
        assert late is not None, "no telemetry stamped after 120 s of sim time"
        assert proc.poll() is None  # still running: it waits for its client, no 30 s end
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and not (hb.base_mode & 128)  # disarmed
        pos = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        # [mm] on the ground at home, as the EKF sees it: its height is the baro's, whose bias wanders
        # 0.5 m (1 sigma, vehicle/sensors.py baro_bias_pa); the truth is checked below (max_altitude_m)
        assert pos is not None and abs(pos.relative_alt) < 1500
    finally:
        code, stdout, stderr = _stop(proc)
        conn.close()
    assert code == 130, stderr
    s = json.loads(out.read_text())
    assert s["interrupted"] is True and s["sim_time_s"] > 120.0
    assert s["max_altitude_m"] < 0.2 and s["flight_end"] == "never took off"
    assert "connect MAVSDK to udp://:" in stderr and "scenario" in stdout


def test_served_run_writes_a_rerun_recording_the_dataframe_api_opens(tmp_path):
    """`sitl run hold --rerun x.rrd` served: the recording holds the flight (its altitude)."""
    rr = pytest.importorskip("rerun")
    port = free_udp_port()
    rrd = tmp_path / "served.rrd"
    proc = _sitl("run", "hold", "--speedup", "20", "--duration", "8", "--quiet", "--rerun", str(rrd),
                 "--mavlink", f"udpout://127.0.0.1:{port}")  # fmt: skip
    code, stdout, stderr = _stop_when_done(proc, 90)
    assert code == 0, stderr
    assert f"rerun         {rrd}" in stdout
    pytest.importorskip("datafusion")  # rerun's dataframe API (rerun-sdk[catalog])
    with rr.server.Server(host="127.0.0.1", datasets={"flight": [str(rrd)]}) as server:
        client = server.client()  # kept alive while the query runs
        table = client.get_dataset("flight").reader(index="sim_time").to_arrow_table()
    assert "/vehicle/position:Scalars:scalars" in table.column_names, table.column_names
    times = table.column("sim_time").to_pylist()
    assert table.num_rows > 200  # 50 Hz of 8 s of the served flight
    assert max(times).total_seconds() == pytest.approx(8.0, abs=0.1)


def _stop_when_done(proc: subprocess.Popen[bytes], timeout_s: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return _stop(proc)
    return proc.returncode, out.decode(errors="replace"), err.decode(errors="replace")


def test_served_bad_params_is_one_line_exit_2():
    """A bad [params] value on a served run: the loader's one line (field, value, range), exit 2."""
    port = free_udp_port()
    proc = _sitl("run", "hold", "--quiet", "--set", "params.MIS_TAKEOFF_ALT=-5",
                 "--mavlink", f"udpout://127.0.0.1:{port}")  # fmt: skip
    code, _out, err = _stop_when_done(proc, 60)
    assert code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "MIS_TAKEOFF_ALT" in lines[0], err


def test_a_tap_that_cannot_work_is_an_error_not_ignored(tmp_path):
    """`--tlog` on an open-loop scenario (no MAVLink telemetry) and `--mavlink` with `--no-serve`."""
    proc = _sitl("run", "hover", "--duration", "0.2", "--quiet", "--tlog", str(tmp_path / "x.tlog"))
    code, _out, err = _stop_when_done(proc, 60)
    assert code == 2 and "--tlog" in err and "Traceback" not in err, err
    proc = _sitl("run", "hold", "--no-serve", "--quiet", "--mavlink", "udpout://127.0.0.1:9")
    code, _out, err = _stop_when_done(proc, 60)
    assert code == 2 and "--mavlink" in err and "Traceback" not in err, err


def test_headless_tlog_is_what_a_ground_station_would_have_received(tmp_path):
    """`sitl run hold --no-serve --tlog`: pymavlink reads it; HEARTBEAT at 1 Hz and ATTITUDE at its
    rate in *sim* time (the stamps advance with time_boot_ms, not with the fast wall clock)."""
    from pymavlink import mavutil

    path = tmp_path / "ci.tlog"
    proc = _sitl("run", "hold", "--no-serve", "--duration", "20", "--quiet", "--tlog", str(path))
    code, stdout, err = _stop_when_done(proc, 120)
    assert code == 0, err
    assert "tlog          " in stdout
    log = mavutil.mavlink_connection(str(path))
    hb_t, att = [], []
    while (m := log.recv_match()) is not None:
        if m.get_type() == "HEARTBEAT":
            hb_t.append(m._timestamp)
        elif m.get_type() == "ATTITUDE":
            att.append((m._timestamp, m.time_boot_ms * 1e-3))
    # 1 Hz of 20 s sim time (the run took far less wall time), plus one at each arming / mode change
    assert 19 <= len(hb_t) <= 30
    assert hb_t[-1] - hb_t[0] == pytest.approx(19.0, abs=1.0)
    assert len(att) > 100
    t0, b0 = att[0]
    for stamp, boot in att:
        assert stamp - t0 == pytest.approx(boot - b0, abs=0.002)  # stamped in sim time


@pytest.mark.long
def test_first_run_answers_within_2_s_of_its_first_heartbeat(tmp_path):
    """On an empty compile cache (NUMBA_CACHE_DIR at a fresh folder) the vehicle compiles before it
    speaks: a PARAM_REQUEST_READ sent after the first HEARTBEAT is answered within 2 s, and the run
    said once that it was compiling."""
    port = free_udp_port()
    conn = _listener(port)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    proc = _sitl("run", "--quiet", "--mavlink", f"udpout://127.0.0.1:{port}", env=env)
    try:
        hb = None
        end = time.monotonic() + 240
        while hb is None and time.monotonic() < end and proc.poll() is None:
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        assert hb is not None, "no heartbeat"
        t_hb = time.monotonic()
        answer = None
        next_send = 0.0
        while answer is None and time.monotonic() - t_hb < 5.0:
            if time.monotonic() >= next_send:
                conn.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
                next_send = time.monotonic() + 0.1
            answer = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.05)
        waited = time.monotonic() - t_hb
    finally:
        _code, _out, err = _stop(proc)
        conn.close()
    assert answer is not None and waited < 2.0, f"PARAM_VALUE after {waited:.2f} s"
    assert err.count("compiling") == 1, err
