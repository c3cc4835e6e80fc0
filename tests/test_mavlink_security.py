"""Issue 11 security: MAVLink 2 message signing, and links that listen only where they are told to.

Real pymavlink ground stations (with ``setup_signing``) talk to a served vehicle over loopback UDP.
"""

from __future__ import annotations

import hashlib
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_util import free_udp_port, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.links import make_link
from bridges.mavlink.signing import KEY_ENV, SigningKeyError, key_from_text, load_key

GCS_SYS, GCS_COMP = 245, 190
os.environ.setdefault("MAVLINK20", "1")  # mavutil: MAVLink 2 from the start (it would swap its parser)
KEY = bytes(range(32))
ROOT = Path(__file__).resolve().parents[1]


def _gcs(port: int, key: bytes | None):
    m = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP, dialect="common"
    )
    if key is not None:
        m.setup_signing(key, sign_outgoing=True)  # and refuses unsigned frames from the vehicle
    return m


def _request_version(m) -> object:
    m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    return wait_for(m, "COMMAND_ACK", lambda a: a.command == mavlink2.MAV_CMD_REQUEST_MESSAGE, 3.0)


def test_key_from_hex_or_passphrase_file_or_environment(tmp_path):
    assert key_from_text(KEY.hex(), "x") == KEY
    assert key_from_text("correct horse\n", "x") == hashlib.sha256(b"correct horse").digest()  # MAVProxy
    f = tmp_path / "key"
    f.write_text(KEY.hex() + "\n")
    assert load_key(str(f), {}) == KEY
    assert load_key(None, {KEY_ENV: "pass"}) == hashlib.sha256(b"pass").digest()
    assert load_key(None, {}) is None
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_key(str(tmp_path / "missing"), {})
    f.write_text("  \n")
    with pytest.raises(SigningKeyError, match="empty"):
        load_key(str(f), {})


def test_cli_bad_key_file_is_one_line_exit_2(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(
        [sys.executable, "-m", "sitl", "run", "--serve", "--mavlink", f"udpin://127.0.0.1:{free_udp_port()}",
         "--mavlink-key", str(tmp_path / "nope"), "--duration", "1"],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--mavlink-key" in lines[0] and "Traceback" not in r.stderr


@pytest.mark.timeout(120)
def test_signing_on_refuses_unsigned_and_wrong_key_answers_signed():
    from sitl.run_loop import ServedVehicle

    port = free_udp_port()
    v = ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=5.0)
    v.endpoint.set_signing_key(KEY)
    with v:
        good, plain, wrong = _gcs(port, KEY), _gcs(port, None), _gcs(port, bytes(32 * [7]))
        try:
            for m in (good, plain, wrong):
                m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = wait_for(good, "HEARTBEAT", lambda h: h.get_srcSystem() == 1, 20)
            assert hb is not None  # the signed GCS verified the vehicle's signature on it
            assert good.mav.signing.goodsig_count > 0 and good.mav.signing.badsig_count == 0
            ack = None
            for _ in range(20):  # the first ticks compile the physics
                ack = _request_version(good)
                if ack is not None:
                    break
            assert ack is not None and ack.result == 0
            refused0 = v.endpoint.stats.rx_unsigned_refused
            assert _request_version(plain) is None  # unsigned: refused, never answered
            assert _request_version(wrong) is None  # signed with another key: refused
            assert v.endpoint.stats.rx_unsigned_refused >= refused0 + 2
        finally:
            for m in (good, plain, wrong):
                m.close()
    assert v.error is None


@pytest.mark.timeout(120)
def test_setup_signing_from_this_machine_switches_signing_on_then_off():
    from sitl.run_loop import ServedVehicle

    port = free_udp_port()
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=5.0) as v:
        m = _gcs(port, None)
        try:
            m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert wait_for(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1, 20) is not None
            m.mav.setup_signing_send(1, 1, list(KEY), int((time.time() - 1_420_070_400) * 1e5))
            end = time.monotonic() + 10
            while v.endpoint.signing_key != KEY and time.monotonic() < end:
                time.sleep(0.05)
            assert v.endpoint.signing_key == KEY
            assert _request_version(m) is None  # now this unsigned GCS is refused
            m.setup_signing(KEY, sign_outgoing=True)
            assert _request_version(m) is not None
            m.mav.setup_signing_send(1, 1, [0] * 32, 0)  # all zeros (signed): signing off
            end = time.monotonic() + 10
            while v.endpoint.signing_key is not None and time.monotonic() < end:
                time.sleep(0.05)
            assert v.endpoint.signing_key is None
        finally:
            m.close()


def _non_loopback_address() -> str | None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.123", 9))  # TEST-NET: no packet is sent
            addr = s.getsockname()[0]
        except OSError:
            return None
    return None if addr.startswith("127.") else addr


def test_links_bind_loopback_by_default_and_udpout_remote_reads_its_peer_only():
    udp_in = make_link(f"udp://:{free_udp_port()}")  # MAVSDK's form without a host
    udp_in.open()
    try:
        assert udp_in.local_address[0] == "127.0.0.1"
    finally:
        udp_in.close()
    local = make_link(f"udpout://127.0.0.1:{free_udp_port()}")
    local.open()
    try:
        assert local.local_address[0] == "127.0.0.1"
    finally:
        local.close()
    addr = _non_loopback_address()
    if addr is None:
        pytest.skip("no non-loopback interface to test a remote udpout on")
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind((addr, 0))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind((addr, 0))
    link = make_link(f"udpout://{addr}:{peer.getsockname()[1]}")
    link.open()
    try:
        host, port = link.local_address
        assert host == addr  # the routed interface, never 0.0.0.0
        stranger.sendto(b"\xfd hello", (host, port))
        peer.sendto(b"\xfd mine", (host, port))
        time.sleep(0.1)
        got = link.read(link.sock)
        assert [d for _p, d in got] == [b"\xfd mine"] and link.rejected == 1
    finally:
        link.close()
        peer.close()
        stranger.close()
