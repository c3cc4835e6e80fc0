"""``sitl run --vehicles N``: one process serving N vehicles with distinct sysids and ports.

Two vehicles are flown at once through the command line, the way a swarm script sees them: vehicle
i (sysid 1+i) sends to the first link's port + i (PX4's 14540+i), both send to the shared ground-
station port. The test arms both and takes both off over pymavlink, checks each one's altitude on its
own link, and reads both summaries from ``--json`` after Ctrl-C. Non-default ports throughout.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_util import command_long, free_udp_port, wait_for

from bridges.mavlink import codec
from sitl.cli import build_parser

os.environ.setdefault("MAVLINK20", "1")
mavutil = pytest.importorskip("pymavlink.mavutil")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

BOOT_TIMEOUT_S = 90.0  # start-up (imports, numba cache) on a loaded 2-core machine
FLIGHT_TIMEOUT_S = 60.0


def _free_port_pair() -> int:
    """A port P with P and P + 1 both free on 127.0.0.1 (the first vehicle's and the second's)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
            if port >= 65535:
                continue
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as b:
                try:
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
                return port
    raise RuntimeError("no two consecutive free UDP ports")


def test_vehicles_option_parses_and_shifts_only_the_api_link() -> None:
    from bridges.mavlink.cli import vehicle_urls as _urls

    args = build_parser().parse_args(["run", "--vehicles", "3"])
    assert [_urls(args, i) for i in range(3)] == [
        ["udpout://127.0.0.1:14540", "udpout://127.0.0.1:14550"],
        ["udpout://127.0.0.1:14541", "udpout://127.0.0.1:14550"],
        ["udpout://127.0.0.1:14542", "udpout://127.0.0.1:14550"],
    ]
    args = build_parser().parse_args(
        [
            "run",
            "--vehicles",
            "2",
            "--mavlink",
            "udpout://127.0.0.1:24540",
            "--mavlink",
            "udpin://0.0.0.0:24550",
        ]
    )
    assert _urls(args, 1) == ["udpout://127.0.0.1:24541", "udpin://0.0.0.0:24550"]


def test_two_vehicles_fly_at_once(tmp_path: Path) -> None:
    api = _free_port_pair()
    gcs_port = free_udp_port()
    summary = tmp_path / "summary.json"
    # the clients listen before the vehicles start: no heartbeat is lost (they repeat anyway)
    links = [mavutil.mavlink_connection(f"udpin:127.0.0.1:{api + i}", source_system=255) for i in (0, 1)]
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
    cmd = [sys.executable, "-m", "sitl", "run", "hover", "--quiet", "--vehicles", "2", "--speedup", "4",
           "--mavlink", f"udpout://127.0.0.1:{api}", "--mavlink", f"udpout://127.0.0.1:{gcs_port}",
           "--json", str(summary), "--log", str(tmp_path / "log.csv")]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        # the ground station hears both vehicles, by their own sysids
        seen: set[int] = set()
        deadline = time.monotonic() + BOOT_TIMEOUT_S
        while seen != {1, 2} and time.monotonic() < deadline:
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if hb is not None:
                seen.add(hb.get_srcSystem())
        assert seen == {1, 2}, f"heartbeats from {seen} only"
        # each API link carries its own vehicle; arm and take off both before waiting for either
        for sysid, link in zip((1, 2), links, strict=True):
            health = wait_for(
                link, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & codec.SENSOR_PREARM, 60
            )
            assert health is not None and health.get_srcSystem() == sysid
        for sysid, link in zip((1, 2), links, strict=True):
            ack = command_long(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=sysid)
            assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED, f"vehicle {sysid}: {ack}"
            ack = command_long(link, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0, target_system=sysid)
            assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED, f"vehicle {sysid}: {ack}"
        positions = {}
        for sysid, link in zip((1, 2), links, strict=True):
            pos = wait_for(
                link,
                "GLOBAL_POSITION_INT",
                lambda p, s=sysid: p.get_srcSystem() == s and p.relative_alt > 4000,
                FLIGHT_TIMEOUT_S,
            )
            assert pos is not None, f"vehicle {sysid} did not climb above 4 m"
            positions[sysid] = pos
        # both in the air at the same time, 5 m apart (vehicle 2 east of vehicle 1)
        other = wait_for(links[0], "GLOBAL_POSITION_INT", lambda p: p.get_srcSystem() == 1, 10)
        assert other is not None and other.relative_alt > 4000
        assert positions[2].lon > positions[1].lon
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        for c in (*links, gcs):
            c.close()
    assert proc.returncode == 130, err.decode()[-2000:]
    doc = json.loads(summary.read_text())
    assert doc["interrupted"] is True and doc["sysid"] == 1
    vehicles = doc["vehicles"]
    assert [v["sysid"] for v in vehicles] == [1, 2]
    for v in vehicles:
        assert v["max_altitude_m"] > 4.0 and v["flight_time_s"] > 0.0 and v["sim_time_s"] > 0.0
        assert Path(v["log"]).exists() and v["log_rows"] > 10
    assert vehicles[0]["urls"][0].endswith(f":{api}") and vehicles[1]["urls"][0].endswith(f":{api + 1}")
    assert vehicles[0]["urls"][1] == vehicles[1]["urls"][1] == f"udpout://127.0.0.1:{gcs_port}"
    assert "sysid 2" in out.decode()
