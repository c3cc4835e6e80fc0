"""The battery's link into PX4 (bridges/px4/payload_link.py) against a fake of PX4's payload link.

The fake is a UDP socket on a free port that speaks as PX4 sysid 1 / compid 1 with pymavlink: a
HEARTBEAT, then PARAM_VALUE answers from a small parameter table that PARAM_SET changes, and it
records SERIAL_CONTROL (MAVLink shell) lines. Port numbers are free ports, never PX4's defaults.
"""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import new_link, param_from_wire, param_to_wire, text_field
from bridges.px4.payload_link import PARAM_RETRY_US, Px4PayloadLink

INT32 = mavlink2.MAV_PARAM_TYPE_INT32


class FakePx4:
    """PX4's end of the payload link: parameters, a shell, and whatever it was sent."""

    def __init__(self, params: dict[str, int]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.params = dict(params)
        self.link = new_link(1, 1)
        self.parser = new_link(255, 0)
        self.peer: tuple[str, int] | None = None
        self.received: list = []
        self.shell: list[str] = []

    def send(self, msg) -> None:
        assert self.peer is not None
        self.sock.sendto(msg.pack(self.link), self.peer)

    def heartbeat(self, to: tuple[str, int]) -> None:
        self.peer = to
        self.send(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))

    def serve(self) -> None:
        """Answer everything that arrived so far, as PX4 would."""
        while True:
            try:
                data, self.peer = self.sock.recvfrom(65536)
            except BlockingIOError:
                return
            for m in self.parser.parse_buffer(data) or []:
                self.received.append(m)
                kind = m.get_type()
                if kind in ("PARAM_REQUEST_READ", "PARAM_SET"):
                    name = text_field(m.param_id)
                    if kind == "PARAM_SET":
                        self.params[name] = int(param_from_wire(m.param_value, m.param_type))
                    if name in self.params:
                        wire = param_to_wire(self.params[name], INT32)
                        self.send(mavlink2.MAVLink_param_value_message(name.encode(), wire, INT32, 1000, 0))
                elif kind == "SERIAL_CONTROL":
                    self.shell.append(bytes(m.data[: m.count]).decode())

    def close(self) -> None:
        self.sock.close()


def _exchange(link: Px4PayloadLink, px4: FakePx4, t0_us: int, rounds: int) -> None:
    import time

    for k in range(rounds):
        time.sleep(0.01)  # loopback delivery
        link.poll(t0_us + k * PARAM_RETRY_US)
        time.sleep(0.01)
        px4.serve()


def test_stock_px4_gets_the_battery_parameters_and_a_restart_warning():
    px4 = FakePx4({"COM_FLTT_LOW_ACT": 3, "SIM_BAT_ENABLE": 1})  # stock PX4 v1.16 SITL values
    lines: list[str] = []
    link = Px4PayloadLink(1, 180, 0, px4.port, log=lines.append)
    link.open()
    try:
        px4.heartbeat(("127.0.0.1", link.port))
        _exchange(link, px4, 0, 4)
    finally:
        link.close()
        px4.close()
    assert px4.params == {"COM_FLTT_LOW_ACT": 1, "SIM_BAT_ENABLE": 0}
    assert px4.shell == []  # the running battery simulator is left alone (see payload_link)
    assert link.stats.battery_simulator_running
    assert any("COM_FLTT_LOW_ACT 3 -> 1" in ln for ln in lines)
    assert any("restart PX4" in ln and "PX4_PARAM_SIM_BAT_ENABLE=0" in ln for ln in lines)
    assert any("parameters for the MAVLink battery are in place" in ln for ln in lines)
    sets = [m for m in px4.received if m.get_type() == "PARAM_SET"]
    assert len(sets) == 2 and all(m.target_system == 1 and m.target_component == 1 for m in sets)


def test_px4_started_as_the_bridge_says_is_left_alone():
    px4 = FakePx4({"COM_FLTT_LOW_ACT": 1, "SIM_BAT_ENABLE": 0})
    lines: list[str] = []
    link = Px4PayloadLink(1, 180, 0, px4.port, log=lines.append)
    link.open()
    try:
        px4.heartbeat(("127.0.0.1", link.port))
        _exchange(link, px4, 0, 3)
    finally:
        link.close()
        px4.close()
    assert not [m for m in px4.received if m.get_type() in ("PARAM_SET", "SERIAL_CONTROL")]
    assert link.stats.params_set == [] and not link.stats.battery_simulator_running


def test_nothing_is_asked_before_px4_speaks_and_other_systems_are_ignored():
    px4 = FakePx4({"COM_FLTT_LOW_ACT": 3, "SIM_BAT_ENABLE": 1})
    other = new_link(7, 1)  # another vehicle's autopilot on the same port must not count as PX4
    link = Px4PayloadLink(1, 180, 0, px4.port, log=lambda _s: None)
    link.open()
    try:
        hb = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(other)
        px4.sock.sendto(hb, ("127.0.0.1", link.port))
        _exchange(link, px4, 0, 2)
        assert px4.received == []
    finally:
        link.close()
        px4.close()
