"""A DroneCAN node of the simulated power system, on python-can (virtual bus or SocketCAN).

It publishes, on the simulation's clock:

* ``uavcan.protocol.NodeStatus`` at 1 Hz (uptime = simulation seconds, health, mode OPERATIONAL);
* ``uavcan.equipment.power.BatteryInfo`` at 10 Hz: terminal voltage [V], current [A, discharge
  positive], temperature [K], 10 s average power [W], remaining and full-charge energy [Wh]
  (charge x 3.7 V per cell nominal), state of charge [%], IN_USE flag;
* ``uavcan.equipment.esc.Status`` for each ESC at 50 Hz: input voltage = bus voltage [V], ESC input
  current [A], temperature [K], rpm (non-negative, as a quad reports), power_rating_pct = the motor
  command [%], esc_index in PX4 motor order.

Values are the simulation's ground truth (the DSDL float16 fields quantise them: 2^-7 V at 12 V).
Messages are encoded with the ``dronecan`` package (``dronecan.transport.Transfer.to_frames``) and
sent by a thread: the scheduler task only copies numbers into a bounded queue and never blocks. A
full queue, a bus that refuses a frame, or a bus that cannot be opened is reported once (a
warning) and counted in :attr:`DroneCanNode.stats`; none of them stops the run.

The sender's work is Python (dronecan builds and encodes each message in ~0.1 ms) and holds the
GIL, so an unbounded sender halves an as-fast-as-possible loop. It is held to a duty cycle of
:data:`MAX_DUTY` of one core (it sleeps ``work x (1/MAX_DUTY - 1)`` after each snapshot, ``work``
being the thread's own CPU time, so waiting for a loaded CPU does not stretch the pause): ~10x
real time is published in full; a faster run fills the queue and drops (counted, reported once),
as a real 1 Mbit/s bus would have to. On :meth:`DroneCanNode.close` the pause is cut short and the
queue drained at full speed (at most :data:`DRAIN_TIMEOUT_S`); whatever is still unsent then is
counted as dropped: every snapshot is either sent or counted, never lost silently.

Bus spec: ``virtual`` (python-can's in-process bus, channel ``quadsitl``), ``virtual:NAME``,
or ``socketcan:IFACE`` (e.g. ``socketcan:vcan0``).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from common.units import RPM_PER_RAD_S
from vehicle.layout import (
    A_IBAT,
    A_IESC,
    A_OCV,
    A_THROTTLE,
    A_VBUS,
    N_ROTORS,
    P_BAT_CAP,
    P_BAT_NS,
    P_BAT_SOC0,
    P_T_AMB,
    X_CHARGE,
    X_DT_BAT,
    X_DT_ESC,
    X_ROTOR,
)

log = logging.getLogger(__name__)

DEFAULT_NODE_ID = 10
DEFAULT_VIRTUAL_CHANNEL = "quadsitl"
RATE_HZ = 50  # the task rate (ESC status); battery every 5th, node status every 50th
BATTERY_DIVIDER = 5
NODE_STATUS_DIVIDER = 50
NOMINAL_CELL_V = 3.7
QUEUE_SIZE = 512
MAX_DUTY = 0.2  # the sender thread's share of a core (of the GIL) while the simulation runs
DRAIN_TIMEOUT_S = 10.0  # close() waits this long for the queue to drain (a full queue is ~0.1-1 s)


def parse_bus(spec: str) -> tuple[str, str]:
    """``virtual`` / ``virtual:NAME`` / ``socketcan:IFACE`` -> (python-can interface, channel)."""
    kind, _, channel = spec.partition(":")
    if kind == "virtual":
        return "virtual", channel or DEFAULT_VIRTUAL_CHANNEL
    if kind == "socketcan":
        if not channel:
            raise ValueError("--can socketcan needs an interface: socketcan:vcan0")
        return "socketcan", channel
    raise ValueError(f"--can {spec!r}: expected virtual, virtual:NAME or socketcan:IFACE")


def open_bus(spec: str) -> Any:
    """A python-can bus for ``spec`` (raises what python-can raises when it cannot open)."""
    import can

    interface, channel = parse_bus(spec)
    return can.Bus(interface=interface, channel=channel)


class DroneCanNode:
    """A :class:`sitl.runner.Tap` publishing the power system over DroneCAN."""

    name = "dronecan"
    rate_hz = RATE_HZ

    def __init__(
        self, bus: str = "virtual", node_id: int = DEFAULT_NODE_ID, queue_size: int = QUEUE_SIZE
    ) -> None:
        if not 1 <= node_id <= 127:
            raise ValueError(f"DroneCAN node id {node_id} must be 1..127")
        parse_bus(bus)  # fail early on a bad spec
        self.bus_spec = bus
        self.node_id = node_id
        self.stats = {
            "queued": 0,
            "sent_snapshots": 0,
            "sent_frames": 0,
            "sent_transfers": 0,
            "dropped": 0,
            "bus_errors": 0,
        }  # every queued snapshot ends up sent or dropped: queued == sent_snapshots + dropped (bus up)
        self._queue: queue.Queue[tuple[Any, ...] | None] = queue.Queue(queue_size)
        self._warned: set[str] = set()
        self._bus: Any = None
        self._thread: threading.Thread | None = None
        self._tick = 0
        self._transfer_ids: dict[str, int] = {}
        self._power_avg_w = 0.0
        self._sim: Any = None
        self._draining = threading.Event()  # set by close(): no duty cycle, wake a pausing sender
        self._abort = False  # set by close() after DRAIN_TIMEOUT_S: count the rest as dropped

    # --- the Tap protocol -----------------------------------------------------------------------
    def start(self, sim: Any, flight_state: Callable[[], Any] | None = None) -> None:
        self._sim = sim
        self._x, self._aux, self._p = sim.x, sim.aux, sim.p
        try:
            self._bus = open_bus(self.bus_spec)
        except Exception as exc:  # absent interface, missing driver: report once, run without CAN
            self._warn("open", f"DroneCAN: cannot open bus {self.bus_spec!r} ({exc}); CAN output disabled")
            self._bus = None
            return
        self._thread = threading.Thread(target=self._sender, name="dronecan-tx", daemon=True)
        self._thread.start()

    def __call__(self, time_us: int) -> None:
        """Snapshot the numbers due now and queue them (never blocks)."""
        x, aux, p = self._x, self._aux, self._p
        tick = self._tick
        self._tick = tick + 1
        v_bus = float(aux[A_VBUS])
        self._put(
            (
                "esc",
                v_bus,
                [float(aux[A_IESC + k]) for k in range(N_ROTORS)],
                [float(x[X_ROTOR + k]) for k in range(N_ROTORS)],
                [float(aux[A_THROTTLE + k]) for k in range(N_ROTORS)],
                [float(p[P_T_AMB] + x[X_DT_ESC + k]) for k in range(N_ROTORS)],
            )
        )
        if tick % BATTERY_DIVIDER == 0:
            i_bat = float(aux[A_IBAT])
            a = 1.0 / (10.0 * RATE_HZ / BATTERY_DIVIDER)  # 10 s exponential average
            self._power_avg_w = (1.0 - a) * self._power_avg_w + a * v_bus * i_bat if tick else v_bus * i_bat
            soc0, cap = float(p[P_BAT_SOC0]), float(p[P_BAT_CAP])
            soc = min(1.0, max(0.0, soc0 - float(x[X_CHARGE]) / cap))
            full_wh = cap * float(p[P_BAT_NS]) * NOMINAL_CELL_V / 3600.0
            t_bat = float(p[P_T_AMB] + x[X_DT_BAT])
            self._put(("battery", v_bus, i_bat, float(aux[A_OCV]), soc, self._power_avg_w, full_wh, t_bat))
        if tick % NODE_STATUS_DIVIDER == 0:
            self._put(("status", time_us // 1_000_000))

    def close(self) -> None:
        """Drain the queue (at most :data:`DRAIN_TIMEOUT_S`), stop the thread, shut the bus down.

        The bus is shut down only once the sender has stopped; a snapshot not sent by then is
        counted in ``stats["dropped"]``.
        """
        if self._thread is not None:
            self._draining.set()  # the run is over: no duty cycle, and a pause in progress ends
            t_end = time.monotonic() + DRAIN_TIMEOUT_S
            try:
                self._queue.put(None, timeout=DRAIN_TIMEOUT_S)
            except queue.Full:
                pass
            self._thread.join(timeout=max(0.0, t_end - time.monotonic()))
            if self._thread.is_alive():  # a bus too slow to drain: stop after the frame in flight
                self._abort = True
                self._warn("drain", f"DroneCAN: not drained in {DRAIN_TIMEOUT_S:g} s, rest dropped")
                self._queue.put(None)  # room soon: the sender now discards; a second mark is harmless
                self._thread.join()
            self._thread = None
            while True:  # left behind by an aborted drain (or the stop mark that found no room)
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is not None:
                    self.stats["dropped"] += 1
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    # --- internals ------------------------------------------------------------------------------
    def _warn(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.warning(text)

    def _put(self, item: tuple[Any, ...]) -> None:
        if self._bus is None:
            self.stats["dropped"] += 1
            return
        try:
            self._queue.put_nowait(item)
            self.stats["queued"] += 1
        except queue.Full:
            self.stats["dropped"] += 1
            self._warn("full", "DroneCAN: transmit queue full, dropping messages (counted in stats)")

    def messages(self, item: tuple[Any, ...]) -> list[Any]:
        """The dronecan messages of one queued snapshot."""
        import dronecan

        kind = item[0]
        if kind == "esc":
            _, v_bus, i_esc, omega, throttle, t_esc_k = item
            return [
                dronecan.uavcan.equipment.esc.Status(
                    error_count=0,
                    voltage=v_bus,
                    current=i_esc[k],
                    temperature=t_esc_k[k],
                    rpm=int(round(abs(omega[k]) * RPM_PER_RAD_S)),
                    power_rating_pct=int(round(100.0 * min(1.0, max(0.0, throttle[k])))),
                    esc_index=k,
                )
                for k in range(N_ROTORS)
            ]
        if kind == "battery":
            _, v_bus, i_bat, _ocv, soc, p_avg, full_wh, t_bat_k = item
            return [
                dronecan.uavcan.equipment.power.BatteryInfo(
                    temperature=t_bat_k,
                    voltage=v_bus,
                    current=i_bat,
                    average_power_10sec=p_avg,
                    remaining_capacity_wh=soc * full_wh,
                    full_charge_capacity_wh=full_wh,
                    hours_to_full_charge=0.0,
                    status_flags=dronecan.uavcan.equipment.power.BatteryInfo().STATUS_FLAG_IN_USE,
                    state_of_health_pct=127,
                    state_of_charge_pct=int(round(100.0 * soc)),
                    state_of_charge_pct_stdev=1,
                    battery_id=0,
                    model_instance_id=0,
                )
            ]
        _, uptime_s = item
        return [dronecan.uavcan.protocol.NodeStatus(uptime_sec=int(uptime_s), health=0, mode=0, sub_mode=0)]

    def _sender(self) -> None:
        import can
        from dronecan.transport import Transfer

        pause = 1.0 / MAX_DUTY - 1.0
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self._abort:
                self.stats["dropped"] += 1
                continue
            t0 = time.thread_time()  # this thread's CPU time: a loaded machine does not inflate it
            self._send_item(item, can, Transfer)
            self.stats["sent_snapshots"] += 1
            if not self._draining.is_set():
                self._draining.wait((time.thread_time() - t0) * pause)  # leave the GIL to the simulation

    def _send_item(self, item: tuple[Any, ...], can: Any, Transfer: Any) -> None:  # noqa: N803
        for msg in self.messages(item):
            key = type(msg).__name__ if not hasattr(msg, "_type") else str(msg._type)
            tid = self._transfer_ids.get(key, 0)
            self._transfer_ids[key] = (tid + 1) & 0x1F
            frames = Transfer(transfer_id=tid, source_node_id=self.node_id, payload=msg).to_frames()
            for f in frames:
                frame = can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True)
                try:
                    self._bus.send(frame, timeout=0.01)
                    self.stats["sent_frames"] += 1
                except (can.CanError, OSError) as exc:
                    self.stats["bus_errors"] += 1
                    self._warn("send", f"DroneCAN: bus refused a frame ({exc}); counting further errors")
                    break
            else:
                self.stats["sent_transfers"] += 1
