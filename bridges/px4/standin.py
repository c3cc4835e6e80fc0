"""A minimal PX4 stand-in for tests and the benchmark: PX4's side of simulator_mavlink, in pymavlink.

PX4 itself is not installable from a package registry, so this client does what the reference
(section C) says PX4 does: it connects to the simulator (retrying), sends one HEARTBEAT and a
``SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION, 5000 us)``, and answers every HIL_SENSOR with a
HIL_ACTUATOR_CONTROLS whose ``time_usec`` is that sensor time (lockstep). It frames what it
receives with the CRC-checked splitter (:mod:`bridges.px4.frames`; frames it cannot check count as
``bad_data``) and decodes each frame with pymavlink, records what it received and sent, answers with
:mod:`bridges.px4.wire` frames, and can be told to delay, stay silent, inject bytes before an
answer, or hang up.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import new_link
from bridges.px4.frames import FrameSplitter
from bridges.px4.wire import WireEncoder
from sitl.messages import HilActuatorControls

MAV_CMD_SET_MESSAGE_INTERVAL = 511
HIL_STATE_QUATERNION_ID = 115
MODE_ARMED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MODE_DISARMED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
FLAG_LOCKSTEP = 1


def connect(host: str, port: int, timeout_s: float = 10.0) -> socket.socket:
    """Connect like PX4's simulator_mavlink: retry until the simulator listens (or time out)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            s = socket.create_connection((host, port), timeout=1.0)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.005)
            continue
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.settimeout(None)
        return s


@dataclass
class StandInLog:
    """What the stand-in saw, in order. ``events`` holds ("rx" | "tx", message type, time_usec)."""

    events: list[tuple[str, str, int]] = field(default_factory=list)
    sensors: list[Any] = field(default_factory=list)  # HIL_SENSOR messages
    gps: list[Any] = field(default_factory=list)
    state_quaternion: list[Any] = field(default_factory=list)
    heartbeats: list[Any] = field(default_factory=list)
    acks: list[Any] = field(default_factory=list)
    other: list[Any] = field(default_factory=list)
    answers: int = 0
    bad_data: int = 0


class Px4StandIn:
    """PX4's side of the lockstep link, run in a thread (:meth:`start`) or inline (:meth:`run`).

    controls(sensor_time_us) -> (controls[16], mode); default: all zeros, disarmed.
    answer_from: the first HIL_SENSOR index to answer (earlier ones are received but not answered,
        i.e. PX4 still booting: the simulator must free-run).
    stop_after: hang up after answering this many HIL_SENSOR messages.
    delay_s(index) -> seconds to wait before answering (to expose a simulator that runs ahead).
    inject(index) -> bytes sent just before the answer to HIL_SENSOR ``index`` (garbage tests).
    answer_time(sensor_time_us) -> the answer's time_usec (default: the sensor time, as PX4).
    """

    def __init__(
        self,
        host: str,
        port: int,
        controls: Callable[[int], tuple[list[float], int]] | None = None,
        answer_from: int = 0,
        stop_after: int | None = None,
        delay_s: Callable[[int], float] | None = None,
        inject: Callable[[int], bytes] | None = None,
        request_state_quaternion: bool = True,
        sysid: int = 1,
        compid: int = 1,
        answer_time: Callable[[int], int] | None = None,
    ) -> None:
        self.host, self.port = host, port
        self.controls = controls or (lambda _t: ([0.0] * 16, MODE_DISARMED))
        self.answer_from = answer_from
        self.stop_after = stop_after
        self.delay_s = delay_s
        self.inject = inject
        self.request_state_quaternion = request_state_quaternion
        self.answer_time = answer_time or (lambda t: t)  # PX4 echoes the sensor time (its clock)
        self.link = new_link(sysid, compid)
        self._wire = WireEncoder(self.link)
        self._splitter = FrameSplitter()
        self.log = StandInLog()
        self.error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.sock: socket.socket | None = None
        self._pending: deque[Any] = deque()

    # --- lifecycle ------------------------------------------------------------------------------
    def start(self) -> Px4StandIn:
        self._thread = threading.Thread(target=self._run_guarded, name="px4-standin", daemon=True)
        self._thread.start()
        return self

    def join(self, timeout: float = 30.0) -> None:
        assert self._thread is not None
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise TimeoutError("PX4 stand-in still running")
        if self.error is not None:
            raise self.error

    def close(self) -> None:
        self._stop.set()
        if self.sock is not None:
            try:
                self.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def _run_guarded(self) -> None:
        try:
            self.run()
        except BaseException as exc:  # reported by join()
            if not self._stop.is_set():
                self.error = exc

    # --- the link -------------------------------------------------------------------------------
    def run(self) -> None:
        """Connect, handshake, answer until the simulator closes, ``stop_after``, or :meth:`close`."""
        sock = connect(self.host, self.port)
        self.sock = sock
        link = self.link
        try:
            hb = mavlink2.MAVLink_heartbeat_message(
                mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 0, 0, mavlink2.MAV_STATE_STANDBY, 3
            )
            out = hb.pack(link)
            if self.request_state_quaternion:
                cmd = mavlink2.MAVLink_command_long_message(
                    0, 0, MAV_CMD_SET_MESSAGE_INTERVAL, 0, HIL_STATE_QUATERNION_ID, 5000, 0, 0, 0, 0, 0
                )
                out += cmd.pack(link)
            sock.sendall(out)
            self.log.events.append(("tx", "HEARTBEAT", 0))
            n_sensor = 0
            pending = self._pending
            while not self._stop.is_set():
                if not pending:
                    data = sock.recv(65536)
                    if not data:
                        return
                    for m in self._messages(data):
                        if self._record(m):
                            pending.append(m)
                while pending:
                    m = pending.popleft()
                    idx = n_sensor
                    n_sensor += 1
                    if idx < self.answer_from:
                        continue
                    if self.delay_s is not None:
                        d = self.delay_s(idx)
                        if d > 0:
                            time.sleep(d)
                            self._drain_nonblocking(sock)
                    out = self.inject(idx) if self.inject is not None else b""
                    controls, mode = self.controls(m.time_usec)
                    t_answer = self.answer_time(m.time_usec)
                    answer = HilActuatorControls(t_answer, list(controls), mode, FLAG_LOCKSTEP)
                    out += self._wire.encode(answer)
                    sock.sendall(out)
                    self.log.answers += 1
                    self.log.events.append(("tx", "HIL_ACTUATOR_CONTROLS", m.time_usec))
                    if self.stop_after is not None and self.log.answers >= self.stop_after:
                        return
        finally:
            sock.close()

    def _drain_nonblocking(self, sock: socket.socket) -> None:
        """Read whatever arrived meanwhile (it must not contain a new HIL_SENSOR in lockstep)."""
        sock.setblocking(False)
        try:
            while True:
                try:
                    data = sock.recv(65536)
                except BlockingIOError:
                    return
                if not data:
                    return
                for m in self._messages(data):
                    if self._record(m):  # recorded in order: in lockstep this is a violation
                        self._pending.append(m)
        finally:
            sock.setblocking(True)

    def _messages(self, data: bytes) -> list[Any]:
        """The pymavlink messages of the checked frames in ``data`` (dropped bytes count as bad_data)."""
        sp = self._splitter
        dropped = sp.stats.garbage_bytes
        sp.feed(data)
        out = []
        decode = self.link.decode
        while (f := sp.next_frame()) is not None:
            out.append(decode(bytearray(f.raw)))
        if sp.stats.garbage_bytes > dropped:
            self.log.bad_data += 1
        return out

    def _record(self, m: Any) -> bool:
        """Record a received message; True if it is a HIL_SENSOR to answer."""
        t = m.get_type()
        lg = self.log
        if t == "HIL_SENSOR":
            lg.sensors.append(m)
            lg.events.append(("rx", t, m.time_usec))
            return True
        if t == "HIL_GPS":
            lg.gps.append(m)
        elif t == "HIL_STATE_QUATERNION":
            lg.state_quaternion.append(m)
        elif t == "HEARTBEAT":
            lg.heartbeats.append(m)
        elif t == "COMMAND_ACK":
            lg.acks.append(m)
        elif t == "BAD_DATA":
            lg.bad_data += 1
        else:
            lg.other.append(m)
        lg.events.append(("rx", t, int(getattr(m, "time_usec", 0))))
        return False
