"""``--tlog`` of the MAVLink endpoint: a served flight driven by pymavlink, read back by pymavlink.

A ServedVehicle (non-default udpin port, x5) with a TlogWriter on its endpoint is armed, taken off,
asked for a message by a COMMAND_LONG with a known id, and landed. Its tlog, read with
``mavutil.mavlink_connection(path)`` and with ``mavlogdump.py`` (a process), holds the vehicle's
HEARTBEATs (from the I/O thread) and BATTERY_STATUS, the client's commands (inbound) and their
COMMAND_ACKs, each command before its ACK and the commands in the order sent, with stamps that
never decrease. ``sitl fly FILE --tlog`` on a small mission records the headless flight too.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_util import command_long as command
from mavlink_util import free_udp_port as free_port
from mavlink_util import wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from bridges.logs.tlog import TlogWriter
from bridges.mavlink import codec
from sitl.run_loop import ServedVehicle

os.environ.setdefault("MAVLINK20", "1")
GCS_SYS, GCS_COMP = 245, 190
REQUEST_ID = mavlink2.MAV_CMD_REQUEST_MESSAGE  # the "COMMAND_LONG with a known id": 512
MAVLOGDUMP = Path(sys.executable).with_name("mavlogdump.py")


def read_tlog(path: Path) -> list:
    log = mavutil.mavlink_connection(str(path), dialect="common")
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() != "BAD_DATA":
            out.append(msg)
    return out


@pytest.fixture(scope="module")
def served_tlog(tmp_path_factory):
    path = tmp_path_factory.mktemp("tlog") / "served.tlog"
    port = free_port()
    tlog = TlogWriter(path)
    v = ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=5.0)
    v.endpoint.tlog = tlog
    sent: list[int] = []
    with v:
        m = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP, dialect="common"
        )
        try:
            m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert m.recv_match(type="HEARTBEAT", blocking=True, timeout=20) is not None
            prearm = codec.SENSOR_PREARM
            assert wait_for(m, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & prearm, 30)
            for cmd, params in (
                (mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                (mavlink2.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 3.0)),
                (REQUEST_ID, (mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS,)),
                (mavlink2.MAV_CMD_NAV_LAND, ()),
            ):
                if cmd == REQUEST_ID:
                    assert wait_for(m, "GLOBAL_POSITION_INT", lambda p: p.relative_alt > 1500, 40)
                ack = command(m, cmd, *params)
                assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED, (cmd, ack)
                sent.append(cmd)
            assert wait_for(m, "BATTERY_STATUS") is not None
        finally:
            m.close()
    assert v.error is None, v.error
    tlog.close()
    return path, sent, tlog.frames_written


def test_served_flight_tlog_read_by_pymavlink(served_tlog):
    path, sent, n_frames = served_tlog
    msgs = read_tlog(path)
    assert len(msgs) == n_frames  # every record is one whole frame
    stamps = [m._timestamp for m in msgs]
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
    assert abs(stamps[0] - time.time()) < 600  # wall clock, seconds since the epoch
    ours = [m for m in msgs if (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)]
    hbs = [m for m in ours if m.get_type() == "HEARTBEAT"]
    assert len(hbs) >= 3 and all(h.autopilot == mavlink2.MAV_AUTOPILOT_PX4 for h in hbs)
    assert any(h.base_mode & 128 for h in hbs)  # the armed heartbeat after the ARM command
    assert any(m.get_type() == "BATTERY_STATUS" for m in ours)
    # inbound: the client's heartbeat and its commands, in the order sent
    theirs = [m for m in msgs if m.get_srcSystem() == GCS_SYS]
    assert any(m.get_type() == "HEARTBEAT" for m in theirs)
    cmds = [m for m in theirs if m.get_type() == "COMMAND_LONG"]
    assert [c.command for c in cmds] == sent
    # each command is followed by its ACK (to the client) and the requested BATTERY_STATUS after its ACK
    index = {id(m): i for i, m in enumerate(msgs)}
    acks = [m for m in ours if m.get_type() == "COMMAND_ACK"]
    for c in cmds:
        ack = next((a for a in acks if a.command == c.command and index[id(a)] > index[id(c)]), None)
        assert ack is not None, f"no COMMAND_ACK for {c.command} after it"
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and ack.target_system == GCS_SYS
    req = next(c for c in cmds if c.command == REQUEST_ID)
    req_ack = next(a for a in acks if a.command == REQUEST_ID and index[id(a)] > index[id(req)])
    assert any(m.get_type() == "BATTERY_STATUS" and index[id(m)] > index[id(req_ack)] for m in ours), (
        "no BATTERY_STATUS after the REQUEST_MESSAGE's ACK"
    )


def test_mavlogdump_reads_the_served_tlog(served_tlog):
    path, sent, _ = served_tlog
    assert MAVLOGDUMP.exists(), MAVLOGDUMP
    out = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--types", "COMMAND_LONG,COMMAND_ACK,BATTERY_STATUS", str(path)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    lines = out.stdout.splitlines()
    assert sum("COMMAND_LONG" in ln for ln in lines) == len(sent)
    assert sum("COMMAND_ACK" in ln for ln in lines) >= len(sent)
    assert any("BATTERY_STATUS" in ln and "voltages" in ln for ln in lines)


def test_sitl_fly_tlog(tmp_path):
    mission = tmp_path / "hop.waypoints"
    mission.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
        "1\t0\t3\t22\t0\t0\t0\t0\t47.397742\t8.545594\t3.0\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.397787\t8.545594\t3.0\t1\n"
        "3\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1\n"
    )
    path = tmp_path / "fly.tlog"
    port = free_port()
    out = subprocess.run(
        [sys.executable, "-m", "sitl.cli", "fly", str(mission), "--duration", "120", "--tlog", str(path),
         "--mavlink", f"udpin://127.0.0.1:{port}"],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parent.parent,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert f"tlog          {path}" in out.stdout
    msgs = read_tlog(path)
    types = [m.get_type() for m in msgs]
    assert "HEARTBEAT" in types and "BATTERY_STATUS" in types and "GLOBAL_POSITION_INT" in types
    assert any(m.get_type() == "HEARTBEAT" and m.base_mode & 128 for m in msgs)  # it flew armed
    stamps = [m._timestamp for m in msgs]
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
