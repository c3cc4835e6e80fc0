"""The tlog is the standard format: pymavlink's own reader gets the frames back in order."""

from __future__ import annotations

import threading

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from bridges.logs.tlog import TlogWriter

T0_US = 1_700_000_000_000_000  # a wall-clock epoch time, as the readers expect


def _frames() -> list[tuple[str, bytes]]:
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    veh = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = []
    for k in range(3):
        hb = mavlink2.MAVLink_heartbeat_message(2, 12, 128 + 1, 65536 * 3, 4, 3)
        out.append(("HEARTBEAT", hb.pack(veh)))
        bat = mavlink2.MAVLink_battery_status_message(
            0, 1, 1, 2500, [12100 - k] + [65535] * 9, 1350 + k, 10 * k, 3 * k, 99 - k
        )
        out.append(("BATTERY_STATUS", bat.pack(veh)))
        cmd = mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0)
        out.append(("COMMAND_LONG", cmd.pack(gcs)))
    return out


def test_round_trip_with_pymavlink(tmp_path):
    path = tmp_path / "flight.tlog"
    frames = _frames()
    with TlogWriter(path) as tlog:
        for i, (_name, frame) in enumerate(frames):
            tlog.write(frame, timestamp_us=T0_US + 20_000 * i)
    assert tlog.frames_written == len(frames)
    log = mavutil.mavlink_connection(str(path))
    got = []
    while (msg := log.recv_match()) is not None:
        got.append((msg.get_type(), msg._timestamp, msg))
    assert [g[0] for g in got] == [f[0] for f in frames]
    stamps = [g[1] for g in got]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert abs(stamps[0] - T0_US * 1e-6) < 1e-3
    bats = [g[2] for g in got if g[0] == "BATTERY_STATUS"]
    assert [b.current_battery for b in bats] == [1350, 1351, 1352]
    assert got[2][2].command == 400 and got[2][2].get_srcSystem() == 255


def test_thread_safe_and_flushed_within_a_second(tmp_path):
    path = tmp_path / "threads.tlog"
    link = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(link)
    tlog = TlogWriter(path, flush_period_s=0.1)
    threads = [threading.Thread(target=lambda: [tlog.write(frame) for _ in range(200)]) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    threading.Event().wait(0.4)  # the flush timer writes through without a close
    assert path.stat().st_size == 800 * (8 + len(frame))
    tlog.close()
    tlog.close()  # idempotent
    log = mavutil.mavlink_connection(str(path))
    n = 0
    while log.recv_match(type="HEARTBEAT") is not None:
        n += 1
    assert n == 800
