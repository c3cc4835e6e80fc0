"""Fuzz a served vehicle over MAVLink: no packet may kill it, starve it or fly it somewhere impossible.

``python bench/fuzz.py --packets 1000000 --seed 1`` starts a :class:`ServedVehicle` in process
(udpin on a free loopback port), optionally flies it to 10 m and holds there (``--flying``, the
default), then sends ``--packets`` datagrams from ``--sockets`` source ports (each its own peer,
so the per-peer flood budget does not simply drop everything):

- random bytes; valid frames truncated or bit-flipped;
- valid-CRC frames of every message type the endpoint handles and the PX4 bridge parses, and of
  the rest of the common dialect, each field drawn from its type's extremes (NaN, +-inf, +-1e30,
  3e38, integer limits, non-ASCII text);
- protocol abuse: mission uploads out of order / too large / with impossible items, mission and
  parameter downloads, PARAM_SET with odd ids and types, commands with impossible parameters,
  off-board set-points that are not finite or not reachable;
- floods: bursts of one message (HEARTBEAT, PARAM_REQUEST_LIST, MISSION_REQUEST_LIST, COMMAND_LONG).

While flying, flight commands are only ever sent with at least one impossible value (they must
all be refused, so the vehicle must keep holding); on the ground (``--ground``) anything goes.
A probe peer sends PARAM_REQUEST_READ every 0.25 s of wall time and times the answer. At the end
it prints (and ``--json`` writes) crashes, unanswered probes, the probe latency, non-finite values
found in the simulation state / autopilot, the altitude band while flying, the endpoint's counters
and the process RSS. ``run()`` is what the CI test calls with a few thousand packets.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import random
import socket
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # python bench/fuzz.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from bridges.mavlink import handlers  # noqa: E402

GCS_SYS, GCS_COMP = 245, 190
PROBE_SYS = 246
PROBE_PERIOD_S = 0.25
NAN, INF = float("nan"), float("inf")
FLOATS = (NAN, INF, -INF, 1e30, -1e30, 3e38, -3e38, 0.0, -0.0, 1.0, -1.0, 1e-40, 500.0, 47.397742)
INT_RANGES = {
    "uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}  # fmt: skip
ENDPOINT_TYPES = tuple(handlers.HANDLERS)
PX4_BRIDGE_TYPES = ("HIL_ACTUATOR_CONTROLS", "HEARTBEAT", "COMMAND_LONG")
FLIGHT_COMMANDS = (
    mavlink2.MAV_CMD_DO_SET_HOME, mavlink2.MAV_CMD_DO_REPOSITION, mavlink2.MAV_CMD_DO_ORBIT,
    mavlink2.MAV_CMD_NAV_TAKEOFF, mavlink2.MAV_CMD_DO_CHANGE_SPEED,
)  # fmt: skip
# messages/commands that legitimately change a flight (a valid LAND lands): not sent while flying
FLIGHT_CHANGING_TYPES = (
    "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET", "MISSION_SET_CURRENT", "PARAM_SET",
    "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE",  # sticks fly the vehicle (and their loss returns it)
    "SETUP_SIGNING",
)  # fmt: skip
BY_NAME = {cls.msgname: cls for cls in mavlink2.mavlink_map.values()}


def _rss_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


class Generator:
    """Seeded packets. ``flying``: nothing that could legitimately change the flight."""

    def __init__(self, seed: int, flying: bool) -> None:
        self.rng = random.Random(seed)
        self.flying = flying
        self.link = mavlink2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.link.robust_parsing = True
        self.kinds = [
            (self.random_bytes, 1), (self.truncated, 1), (self.bit_flipped, 1), (self.extreme, 4),
            (self.abuse, 3), (self.flood, 1),
        ]  # fmt: skip
        self._weights = [w for _, w in self.kinds]
        self._pending: list[bytes] = []
        self._types = [
            n
            for n in (*ENDPOINT_TYPES, *PX4_BRIDGE_TYPES, *BY_NAME)
            if n in BY_NAME and not self._forbidden(n)
        ]

    def _forbidden(self, name: str) -> bool:
        # SETUP_SIGNING from loopback is taken (by design): it would lock the probe out
        return name == "SETUP_SIGNING" or (self.flying and name in FLIGHT_CHANGING_TYPES)

    def next(self) -> bytes:
        if not self._pending:
            fn = self.rng.choices([k for k, _ in self.kinds], self._weights)[0]
            out = fn()
            self._pending = out if isinstance(out, list) else [out]
            self._pending.reverse()
        return self._pending.pop()

    # --- values
    def _float(self) -> float:
        r = self.rng
        return r.choice(FLOATS) if r.random() < 0.7 else r.uniform(-1e6, 1e6)

    def _int(self, t: str) -> int:
        lo, hi = INT_RANGES[t]
        r = self.rng
        return r.choice((lo, hi, 0, 1, lo + 1, hi - 1)) if r.random() < 0.6 else r.randint(lo, hi)

    def _value(self, t: str, n: int) -> Any:
        if t == "char":
            return bytes(self.rng.randrange(256) for _ in range(n))
        one = self._float if t in ("float", "double") else (lambda: self._int(t))
        return [one() for _ in range(n)] if n else one()

    def _message(self, name: str, **fixed: Any) -> Any:
        cls = BY_NAME[name]
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        args = []
        for f, t in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            if f in fixed:
                args.append(fixed[f])
            elif f == "target_system":
                args.append(self.rng.choice((1, 1, 1, 0, 2)))
            elif f == "target_component":
                args.append(self.rng.choice((1, 1, 0, 190)))
            else:
                args.append(self._value(t.replace("_mavlink_", ""), lengths[f]))
        return cls(*args)

    def _pack(self, msg: Any) -> bytes:
        try:
            return bytes(msg.pack(self.link))
        except (struct.error, OverflowError, ValueError, TypeError):
            return b"\xfd\x00"  # a value pymavlink cannot pack: sent as garbage instead

    # --- kinds
    def random_bytes(self) -> bytes:
        r = self.rng
        head = bytes((r.choice((0xFD, 0xFE, r.randrange(256))),))
        return head + bytes(r.randrange(256) for _ in range(r.randrange(0, 300)))

    def _valid_frame(self) -> bytes:
        return self._pack(self._message(self.rng.choice(self._types)))

    def truncated(self) -> bytes:
        f = self._valid_frame()
        return f[: self.rng.randrange(0, max(1, len(f)))]

    def bit_flipped(self) -> bytes:
        f = bytearray(self._valid_frame())
        for _ in range(self.rng.randint(1, 3)):
            i = self.rng.randrange(len(f))
            f[i] ^= 1 << self.rng.randrange(8)
        return bytes(f)

    def extreme(self) -> bytes:
        r = self.rng
        pool = ENDPOINT_TYPES + PX4_BRIDGE_TYPES
        name = r.choice(pool) if r.random() < 0.7 else r.choice(self._types)
        if self._forbidden(name):
            return self.impossible_command()
        return self._pack(self._message(name))

    def impossible_command(self) -> bytes:
        """A flight command or set-point with at least one impossible value (must be refused)."""
        r = self.rng
        bad = r.choice((NAN, INF, -INF, 1e30, 3e38, 300.0, -200.0, 1e7))
        kind = r.randrange(4)
        if kind == 0:
            cmd = r.choice(FLIGHT_COMMANDS)
            p = [r.choice((NAN, 0.0, 1.0, -1.0, 5.0)) for _ in range(4)] + [47.397742, 8.545594, 500.0]
            slot = r.choice((4, 5, 6)) if cmd != mavlink2.MAV_CMD_DO_CHANGE_SPEED else 1
            if cmd == mavlink2.MAV_CMD_NAV_TAKEOFF:
                slot = 6  # its lat/lon are checked too, but a valid altitude would climb
            if slot == 6:  # an altitude: only values no multicopter flies to (300 m is a real one)
                bad = r.choice((INF, -INF, 1e30, 3e38, 1e7, -1e4))
            p[slot] = bad if not (math.isnan(bad) and slot in (4, 5, 6)) else INF
            if cmd == mavlink2.MAV_CMD_DO_SET_HOME:
                p[0] = 0.0  # param1 = 1 is "here", a valid home
            if cmd == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
                p[1] = INF
            return self._pack(mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        if kind == 1:
            cmd = r.choice(FLIGHT_COMMANDS[:3])
            x = r.choice((2**31 - 2, -(2**31), 2_000_000_000, -1_900_000_000))
            return self._pack(
                mavlink2.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, 0, 0, 0, NAN, x, 85_000_000, 500.0)
            )
        if kind == 2:
            vals = [0.0, 0.0, -10.0, 0.0, 0.0, 0.0]
            vals[r.randrange(6)] = r.choice((NAN, INF, -INF, 1e30, -3e38))
            mask = r.choice((2552, 2503))  # position or velocity: the bad value sits in the used half
            if mask == 2552:
                vals[r.randrange(3)] = r.choice((INF, -INF, 1e30))
            else:
                vals[3 + r.randrange(3)] = r.choice((NAN, INF, 1e30))
            return self._pack(
                mavlink2.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, mask, *vals, 0, 0, 0, 0, 0)
            )
        q = [r.choice((NAN, INF, 1.0)), 0.0, 0.0, 0.0]
        thrust = r.choice((NAN, INF, -1.0, 2.0, 0.5))
        if math.isfinite(q[0]) and 0.0 <= thrust <= 1.0:
            thrust = NAN
        return self._pack(mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0, 0, 0, thrust))

    def abuse(self) -> list[bytes]:
        r = self.rng
        k = r.randrange(6)
        if k == 0:  # mission upload with impossible items, out of order, huge counts
            n = r.choice((1, 3, 500, 501, 65535))
            out = [self._pack(mavlink2.MAVLink_mission_count_message(1, 1, n, r.choice((0, 0, 1, 2, 255))))]
            for _ in range(r.randint(1, 4)):
                x = r.choice((2_140_000_000, -(2**31), 0, 473_977_420))
                z = r.choice((NAN, INF, 1e30, 10.0, -1e7))
                out.append(self._pack(mavlink2.MAVLink_mission_item_int_message(
                    1, 1, r.randrange(0, 5), r.choice((0, 3, 5, 6, 2, 1)),
                    r.choice((16, 21, 22, 178, 20, 9999)), 0, 1, self._float(), self._float(),
                    self._float(), self._float(), x, 85_455_940, z, 0,
                )))  # fmt: skip
                out.append(self._pack(mavlink2.MAVLink_mission_item_message(
                    1, 1, r.randrange(0, 5), 3, 16, 0, 1, 0, 0, 0, NAN, r.choice((NAN, INF, 300.0, 47.39)),
                    r.choice((NAN, 8.5, 200.0)), r.choice((NAN, 10.0, INF)), 0,
                )))  # fmt: skip
            if r.random() < 0.3:
                out.append(self._pack(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0)))
            return out
        if k == 1:
            return [
                self._pack(mavlink2.MAVLink_mission_request_list_message(1, 1, r.choice((0, 1, 2, 255))))
            ] + [
                self._pack(
                    mavlink2.MAVLink_mission_request_int_message(1, 1, r.randrange(-1, 600) & 0xFFFF, 0)
                )
                for _ in range(r.randint(1, 5))
            ]
        if k == 2:
            pid = r.choice((b"MIS_TAKEOFF_ALT", b"\xc3\xa9\xff", b"", b"A" * 16, b"BAT_N_CELLS", b"NO_SUCH"))
            out = [
                self._pack(
                    mavlink2.MAVLink_param_request_read_message(
                        1, 1, pid, r.choice((-1, 0, 5, 32767, -32768))
                    )
                )
            ]
            if not self.flying:
                out.append(
                    self._pack(
                        mavlink2.MAVLink_param_set_message(1, 1, pid, self._float(), r.randrange(0, 12))
                    )
                )
            return out
        if k == 3:
            return [self._pack(mavlink2.MAVLink_param_request_list_message(1, 1))]
        if k == 4 or self.flying:
            return [self.impossible_command()]
        cmd = r.choice(list(range(0, 600, 7)) + [400, 176, 179, 192, 178, 511, 512, 520, 420, 246, 300])
        p = [self._float() for _ in range(7)]
        return [self._pack(mavlink2.MAVLink_command_long_message(1, 1, cmd, r.randrange(256), *p))]

    def flood(self) -> list[bytes]:
        r = self.rng
        options = [
            mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
            mavlink2.MAVLink_param_request_list_message(1, 1),
            mavlink2.MAVLink_mission_request_list_message(1, 1, 0),
            mavlink2.MAVLink_command_long_message(
                1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
            ),
        ]
        frame = self._pack(r.choice(options))
        return [frame] * r.randint(50, 500)


def _is_answer(m: Any) -> bool:
    return m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT"


class Probe(threading.Thread):
    """A second peer: PARAM_REQUEST_READ every PROBE_PERIOD_S, the answer timed."""

    def __init__(self, port: int, timeout_s: float) -> None:
        super().__init__(name="fuzz-probe", daemon=True)
        self.port, self.timeout_s = port, timeout_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)  # x5 streams
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.link = mavlink2.MAVLink(None, srcSystem=PROBE_SYS, srcComponent=GCS_COMP)
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.sent = self.answered = self.unanswered = 0
        self.latencies: list[float] = []
        self.stop = threading.Event()
        self.heartbeats = 0
        self.first_try_misses = 0

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.link), ("127.0.0.1", self.port))

    def command(self, cmd: int, *p: float, timeout: float = 5.0) -> int | None:
        p = tuple(p) + (0.0,) * (7 - len(p))
        self.send(mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self._recv():
                if m.get_type() == "COMMAND_ACK" and m.command == cmd:
                    return int(m.result)
        return None

    def _recv(self) -> list[Any]:
        try:
            data, _ = self.sock.recvfrom(65535)
        except (TimeoutError, BlockingIOError):
            return []
        out = self.parser.parse_buffer(data) or []
        self.heartbeats += sum(1 for m in out if m.get_type() == "HEARTBEAT")
        return out

    def ready(self, timeout_s: float = 60.0) -> bool:
        """Wait until the vehicle answers at all (its first ticks compile the physics)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.send(mavlink2.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
            t = time.monotonic() + 0.5
            while time.monotonic() < t:
                if any(m.get_type() == "PARAM_VALUE" for m in self._recv()):
                    return True
        return False

    def run(self) -> None:
        """Ask, and ask again every PROBE_PERIOD_S until answered (as a ground station retries: a
        flood may overflow the kernel's socket buffer and drop any datagram); unanswered after
        ``timeout_s`` counts. ``first_try_misses`` counts the answers that needed a retry."""
        while not self.stop.is_set():
            t0 = time.monotonic()
            self.sent += 1
            got = False
            tries = 0
            while time.monotonic() - t0 < self.timeout_s and not got:
                self.send(mavlink2.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
                tries += 1
                t_try = time.monotonic()
                while time.monotonic() - t_try < PROBE_PERIOD_S and time.monotonic() - t0 < self.timeout_s:
                    if any(_is_answer(m) for m in self._recv()):
                        got = True
                        break
            if got:
                self.answered += 1
                self.latencies.append(time.monotonic() - t0)
                self.first_try_misses += tries > 1
            else:
                self.unanswered += 1
            self.stop.wait(max(0.0, PROBE_PERIOD_S - (time.monotonic() - t0)))


def _non_finite(v: Any) -> list[str]:
    """Where non-finite values sit in the simulation state or the autopilot's targets."""
    out = []
    if not np.isfinite(v.sim.x).all():
        out.append("sim.x")
    ap = v.autopilot
    home = ap.home
    if home is not None and not all(math.isfinite(c) for c in home):
        out.append("autopilot.home")
    ob = getattr(ap, "offboard", None)
    if ob is not None:  # the set-point in force (NaN fields of the unused kind are fine)
        used = {"position": ob.pos, "velocity": ob.vel, "attitude": ob.q}.get(ob.kind)
        if used is not None and not np.isfinite(np.asarray(used, dtype=float)).all():
            out.append(f"autopilot.offboard.{ob.kind}")
    return out


def _send_all(
    port: int, packets: int, seed: int, flying: bool, sockets: int, rate_pps: float, done: Any
) -> None:
    """The sender, a process of its own: a sender thread beside the vehicle starves the vehicle's
    threads of the GIL, and the kernel then drops the probe's datagrams along with the fuzz."""
    gen = Generator(seed, flying)
    socks = []
    for _ in range(sockets):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    dest = ("127.0.0.1", port)
    t0 = time.monotonic()
    for i in range(packets):
        data = gen.next()
        try:
            socks[i % sockets].sendto(data, dest)
        except OSError:
            pass
        if rate_pps > 0 and i % 100 == 0:
            lag = (i / rate_pps) - (time.monotonic() - t0)
            if lag > 0:
                time.sleep(lag)
        if i % 1000 == 0:
            done.value = i
    done.value = packets
    for s in socks:
        s.close()


def _fly_to_hold(v: Any, probe: Probe, alt_m: float) -> None:
    until = time.monotonic() + 60
    while v.autopilot.status.gps_fix_type < 3 and time.monotonic() < until:
        time.sleep(0.05)
    for _ in range(20):
        if probe.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0:
            break
        time.sleep(0.2)
    else:
        raise RuntimeError("fuzz: the vehicle does not arm")
    if probe.command(mavlink2.MAV_CMD_NAV_TAKEOFF, NAN, 0, 0, NAN, NAN, NAN, alt_m) != 0:
        raise RuntimeError("fuzz: takeoff refused")
    until = time.monotonic() + 60
    while time.monotonic() < until:
        if -v.sim.truth().position_ned_m[2] > alt_m - 0.3 and v.autopilot.status.mode_name == "HOLD":
            break
        time.sleep(0.05)
    time.sleep(1.0)


def run(
    packets: int = 10_000,
    seed: int = 1,
    flying: bool = True,
    sockets: int = 32,
    speedup: float = 5.0,
    rate_pps: float = 0.0,
    probe_timeout_s: float = 0.5,
    alt_m: float = 10.0,
    port: int | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Fuzz a served vehicle with ``packets`` datagrams; the report as a dict (see the module doc)."""
    from sitl.run_loop import ServedVehicle

    if port is None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
    report: dict[str, Any] = {"packets": packets, "seed": seed, "flying": flying, "speedup": speedup}
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=speedup) as v:
        probe = Probe(port, probe_timeout_s)
        probe.send(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        if not probe.ready():
            raise RuntimeError("fuzz: the vehicle never answered")
        if flying:
            _fly_to_hold(v, probe, alt_m)
        alt0 = -float(v.sim.truth().position_ned_m[2])
        rss0 = _rss_mb()  # the vehicle up and flying: what follows is the fuzz's
        alt_lo = alt_hi = alt0
        non_finite: set[str] = set()
        probe.start()
        ctx = mp.get_context("spawn")
        done = ctx.Value("q", 0)
        sender = ctx.Process(target=_send_all, args=(port, packets, seed, flying, sockets, rate_pps, done))
        t0 = time.monotonic()
        sender.start()
        last_print = t0
        while sender.is_alive():
            sender.join(0.25)
            alt = -float(v.sim.truth().position_ned_m[2])
            alt_lo, alt_hi = min(alt_lo, alt), max(alt_hi, alt)
            non_finite.update(_non_finite(v))
            if v.error is not None or not v._thread.is_alive():
                sender.terminate()
                break
            if progress and time.monotonic() - last_print >= 10.0:
                last_print = time.monotonic()
                rss = _rss_mb()
                print(f"  {done.value} packets in {last_print - t0:.0f} s, alt {alt:.2f} m, "
                      f"probes {probe.answered}/{probe.sent}, rss {rss:.0f} MB", flush=True)  # fmt: skip
        sent = int(done.value)
        send_errors = 0
        wall = time.monotonic() - t0
        time.sleep(1.0)  # let the inbox drain, then one more look
        non_finite.update(_non_finite(v))
        alt_end = -float(v.sim.truth().position_ned_m[2])
        alt_lo, alt_hi = min(alt_lo, alt_end), max(alt_hi, alt_end)
        probe.stop.set()
        probe.join(timeout=5)
        armed = bool(v.autopilot.status.armed)
        mode = v.autopilot.status.mode_name
        crashed = v.error is not None or not v._thread.is_alive() or not v.endpoint._thread.is_alive()
        st = v.endpoint.stats
        lat = sorted(probe.latencies)
        report.update(
            sent=sent,
            send_errors=send_errors,
            wall_s=round(wall, 1),
            rate_pps=round(sent / wall) if wall > 0 else 0,
            crashes=int(crashed),
            error=repr(v.error) if v.error is not None else None,
            probes_sent=probe.sent,
            probes_unanswered=probe.unanswered,
            probes_retried=probe.first_try_misses,
            probe_p99_ms=round(1e3 * lat[min(len(lat) - 1, int(0.99 * len(lat)))], 1) if lat else None,
            probe_max_ms=round(1e3 * lat[-1], 1) if lat else None,
            non_finite_in_state=sorted(non_finite),
            alt_start_m=round(alt0, 2),
            alt_min_m=round(alt_lo, 2),
            alt_max_m=round(alt_hi, 2),
            alt_end_m=round(alt_end, 2),
            armed_end=armed,
            mode_end=mode,
            rx_messages=st.rx_messages,
            rx_bad_frames=st.rx_bad_frames,
            rx_truncated=st.rx_truncated,
            rx_flood_dropped=st.rx_flood_dropped,
            refused=st.refused,
            handler_errors=st.handler_errors,
            faults=dict(st.faults),
            rss_start_mb=round(rss0, 1),
            rss_end_mb=round(_rss_mb(), 1),
        )
    probe.sock.close()
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--packets", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--ground", action="store_true", help="fuzz on the ground (anything goes)")
    ap.add_argument("--sockets", type=int, default=32, help="source ports (peers)")
    ap.add_argument("--speedup", type=float, default=5.0)
    ap.add_argument("--rate", type=float, default=0.0, help="packets/s (0: as fast as possible)")
    ap.add_argument("--probe-timeout", type=float, default=2.0, help="[s] a probe unanswered after this")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    print(f"fuzz: {args.packets} packets, seed {args.seed}, {'ground' if args.ground else 'flying at 10 m'}, "
          f"x{args.speedup:g}, load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    r = run(args.packets, args.seed, not args.ground, args.sockets, args.speedup, args.rate,
            args.probe_timeout, progress=True)  # fmt: skip
    for k, val in r.items():
        print(f"{k:22s} {val}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    ok = r["crashes"] == 0 and r["probes_unanswered"] == 0 and not r["non_finite_in_state"]
    if r["flying"]:
        ok = ok and r["alt_min_m"] > r["alt_start_m"] - 1.0 and r["alt_max_m"] < r["alt_start_m"] + 1.0
    print("fuzz:", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
