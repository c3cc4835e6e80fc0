"""The simulated pack's BATTERY_STATUS into PX4, on PX4's "onboard payload" MAVLink link.

Why this link (PX4 v1.16 source): ``simulator_mavlink`` (the TCP link) handles no BATTERY_STATUS;
every ``mavlink`` instance does (``MavlinkReceiver::handle_message_battery_status``: sysid = PX4's
own, compid not PX4's), and a UDP instance adopts the first localhost sender as its partner and
from then on streams to it. ``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`` starts, per
instance N, the GCS link (18570+N), the API link (14580+N -> 14540+N, where MAVSDK is) and an
onboard payload link ``mavlink start -u 14280+N -m onboard -o 14030+N``. This module binds
**127.0.0.1:14030+N** (the payload link's own remote port) and sends to 14280+N: PX4 adopts exactly
the partner it was configured with, so no link PX4 shares with a ground station or MAVSDK changes.
What PX4 streams back on that link is read and dropped (PARAM_VALUE and HEARTBEAT are used).

Over the same link the bridge sets what stock PX4 v1.16 needs to take a MAVLink battery (and says so
in its log):

- ``COM_FLTT_LOW_ACT`` -> 1 (warn): PX4's MAVLink battery input never fills ``time_remaining_s``
  (it stays 0 s), so the remaining-flight-time failsafe would return to launch right after take-off
  (and "None" is no way out: with ``COM_FAIL_ACT_T`` > 0 PX4's failsafe framework starts its hold
  delay for any action but Warn, so it holds 5 s at take-off); PX4 says "Failsafe activated" (a
  warning) once at take-off. The percentage failsafes (``BAT_LOW_THR``/``BAT_CRIT_THR``/
  ``BAT_EMERGEN_THR``, ``COM_LOW_BAT_ACT``) stay as they are and do the job.
- ``SIM_BAT_ENABLE`` must be 0 when PX4 starts (its own 4-cell battery simulator publishes a second
  battery, or on the same battery instance as the MAVLink input, so the two alternate). The start
  line the bridge prints has ``PX4_PARAM_SIM_BAT_ENABLE=0`` (rcS sets ``PX4_PARAM_*`` environment
  variables as parameters). If PX4 was started without it, the bridge sets the parameter to 0
  (saved: it holds from PX4's next start on) and says to restart PX4. It does not stop the running
  ``battery_simulator`` (``battery_simulator stop`` through the MAVLink shell works, but the uORB
  battery instance it leaves behind is unadvertised: with real PX4 v1.16 the logger then recorded
  no battery at all when the simulator had advertised first).

The BATTERY_STATUS ``temperature`` is sent in degC: PX4 v1.16 copies the (cdegC) field into its
degC ``battery_status.temperature`` without scaling and multiplies by 100 again when it streams it,
so a correct 2500 cdegC showed as -121 degC (int16 overflow of 250 000).
"""

from __future__ import annotations

import errno
import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import new_link, param_from_wire, param_to_wire, text_field
from bridges.px4.frames import FrameSplitter

PX4_PAYLOAD_LOCAL_BASE_PORT = 14280  # PX4's onboard payload link listens on 14280 + instance
PX4_PAYLOAD_REMOTE_BASE_PORT = 14030  # ... and sends to 14030 + instance (we bind it)
PX4_COMPID = 1  # MAV_COMP_ID_AUTOPILOT1
MSG_ID_HEARTBEAT = 0
MSG_ID_PARAM_VALUE = 22
PARAM_RETRY_US = 1_000_000  # [µs sim] ask again when PX4 has not confirmed a parameter
PARAM_MAX_ASKS = 20  # then give up on that parameter (another PX4 version?) and say so
MAX_DATAGRAMS_PER_POLL = 64

# name -> (value, MAV_PARAM_TYPE, why): parameters the bridge makes PX4 have
REQUIRED_PARAMS: dict[str, tuple[int, int, str]] = {
    "COM_FLTT_LOW_ACT": (
        1,
        mavlink2.MAV_PARAM_TYPE_INT32,
        "PX4 v1.16 reads no remaining flight time from MAVLink BATTERY_STATUS (0 s), so its "
        "flight-time failsafe would RTL at take-off; the percentage failsafes stay",
    ),
    "SIM_BAT_ENABLE": (
        0,
        mavlink2.MAV_PARAM_TYPE_INT32,
        "PX4's own battery simulator would alternate with this simulator's pack",
    ),
}


@dataclass
class PayloadLinkStats:
    """Counters of the payload link (since start)."""

    battery_status_sent: int = 0
    datagrams_received: int = 0
    params_set: list[str] = field(default_factory=list)
    battery_simulator_running: bool = False  # PX4 started with SIM_BAT_ENABLE 1 (restart needed)


class Px4PayloadLink:
    """UDP peer of PX4's onboard payload link: battery out, parameters checked and set."""

    def __init__(
        self,
        sysid: int,
        compid: int,
        local_port: int,
        px4_port: int,
        host: str = "127.0.0.1",
        log: Callable[[str], None] = print,
    ) -> None:
        self.sysid = sysid
        self.local = (host, local_port)
        self.target = (host, px4_port)
        self.log = log
        self.stats = PayloadLinkStats()
        self.mavlink = new_link(sysid, compid)  # our frames on this link
        self._decoder = new_link(255, 0)
        self._splitter = FrameSplitter()
        self._sock: socket.socket | None = None
        self._px4_seen = False
        self._confirmed: set[str] = set()
        self._next_ask_us = 0
        self._asks = 0
        self._announced = False

    @property
    def port(self) -> int:
        """The bound local port (the real one once opened, e.g. for port 0)."""
        if self._sock is not None:
            return self._sock.getsockname()[1]
        return self.local[1]

    def open(self) -> None:
        """Bind the local port (OSError with the reason if it is taken)."""
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(self.local)
        except OSError:
            s.close()
            raise
        s.setblocking(False)
        self._sock = s

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def send(self, frame: bytes) -> bool:
        """Send one frame to PX4; False when nobody listens there yet (PX4 still booting)."""
        if self._sock is None:
            return False
        try:
            self._sock.sendto(frame, self.target)
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED, errno.EAGAIN, errno.ENOBUFS):
                return False
            raise
        return True

    def pack(self, msg: Any) -> bytes:
        """A pymavlink message packed as this link's component."""
        return msg.pack(self.mavlink)

    # --- what PX4 sends back ----------------------------------------------------------------------
    def poll(self, time_us: int) -> None:
        """Read what PX4 sent (bounded), answer it, and (re)ask for the parameters when due."""
        sock = self._sock
        if sock is None:
            return
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data = sock.recv(65536)
            except (BlockingIOError, ConnectionRefusedError):
                break
            self.stats.datagrams_received += 1
            self._splitter.feed(data)
        while (f := self._splitter.next_frame()) is not None:
            if f.sysid != self.sysid or f.compid != PX4_COMPID:
                continue
            if f.msgid == MSG_ID_HEARTBEAT:
                if not self._px4_seen:
                    self._px4_seen = True
                    self._next_ask_us = time_us
            elif f.msgid == MSG_ID_PARAM_VALUE:
                self._on_param_value(self._decoder.decode(bytearray(f.raw)))
        missing = [n for n in REQUIRED_PARAMS if n not in self._confirmed]
        if self._px4_seen and missing and time_us >= self._next_ask_us and self._asks <= PARAM_MAX_ASKS:
            self._next_ask_us = time_us + PARAM_RETRY_US
            self._asks += 1
            if self._asks > PARAM_MAX_ASKS:
                self.log(f"px4: PX4 did not confirm {', '.join(missing)} over MAVLink; giving up on it")
                return
            for name in REQUIRED_PARAMS:
                if name not in self._confirmed:
                    ask = mavlink2.MAVLink_param_request_read_message
                    self.send(self.pack(ask(self.sysid, PX4_COMPID, name.encode(), -1)))

    def _on_param_value(self, msg: Any) -> None:
        name = text_field(msg.param_id)
        want = REQUIRED_PARAMS.get(name)
        if want is None or name in self._confirmed:
            return
        value, ptype, why = want
        have = param_from_wire(msg.param_value, int(msg.param_type))
        if have == value:
            self._confirmed.add(name)
            if len(self._confirmed) == len(REQUIRED_PARAMS) and not self._announced:
                self._announced = True
                self.log(
                    "px4: PX4 parameters for the MAVLink battery are in place ("
                    + ", ".join(f"{n} {v[0]}" for n, v in REQUIRED_PARAMS.items())
                    + ")"
                )
            return
        self.log(f"px4: setting PX4 parameter {name} {have:g} -> {value} over MAVLink: {why}")
        self.stats.params_set.append(name)
        ps = mavlink2.MAVLink_param_set_message(
            self.sysid, PX4_COMPID, name.encode(), param_to_wire(value, ptype), ptype
        )
        self.send(self.pack(ps))
        if name == "SIM_BAT_ENABLE" and not self.stats.battery_simulator_running:
            self.stats.battery_simulator_running = True
            self.log(
                "px4: WARNING: PX4 was started with its own battery simulator (SIM_BAT_ENABLE 1): its "
                "4-cell pack stands beside (or alternates with) this simulator's until PX4 restarts; "
                "SIM_BAT_ENABLE is now 0 in PX4's parameters, so restart PX4 (or start it with "
                "PX4_PARAM_SIM_BAT_ENABLE=0)"
            )
