"""A DroneCAN listener node for the CAN tests: a second node on a python-can virtual channel."""

from __future__ import annotations

import threading
import time

import dronecan
from dronecan.driver.python_can import PythonCAN


class Listener:
    """A passive dronecan node on a virtual channel, spun in a thread, collecting messages.

    The node is anonymous, so it never transmits: dronecan's python-can driver calls
    ``flush_tx_buffer()`` after each frame it sends, which python-can's virtual bus does not
    implement, and the error resurfaces in ``spin()``, killing the receive thread (a node with an
    id broadcasts NodeStatus each second: the listener then went deaf mid-run). An exception in the
    receive thread is re-raised by :meth:`close`, so a dead listener is never read as lost frames.

    ``got["bat"]``, ``got["esc"]`` and ``got["status"]`` hold the received transfer events
    (``event.message`` is the decoded message).
    """

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.node = dronecan.node.Node(PythonCAN(channel, bustype="virtual", bitrate=1_000_000), node_id=None)
        self.got: dict[str, list] = {"bat": [], "esc": [], "status": []}
        eq = dronecan.uavcan.equipment
        self.node.add_handler(eq.power.BatteryInfo, lambda e: self.got["bat"].append(e))
        self.node.add_handler(eq.esc.Status, lambda e: self.got["esc"].append(e))
        self.node.add_handler(dronecan.uavcan.protocol.NodeStatus, lambda e: self.got["status"].append(e))
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set():
                self.node.spin(0.02)
        except BaseException as exc:  # re-raised by close(): the test must not read it as lost frames
            self._error = exc

    def close(
        self, expect_esc: int, expect_bat: int = 0, expect_status: int = 0, timeout_s: float = 20.0
    ) -> None:
        """Wait (bounded) until ``expect_esc`` esc.Status, ``expect_bat`` BatteryInfo and
        ``expect_status`` NodeStatus messages arrived, then stop the node.

        Every count a test checks is waited for: the sender sends a tick's BatteryInfo after its
        esc.Status, so stopping on the esc count alone lost the last BatteryInfo when this thread
        was slow to read it (10 of 11 on a loaded machine)."""
        want = {"esc": expect_esc, "bat": expect_bat, "status": expect_status}
        t_end = time.monotonic() + timeout_s
        while (
            any(len(self.got[k]) < n for k, n in want.items())
            and time.monotonic() < t_end
            and self._thread.is_alive()
        ):
            time.sleep(0.05)
        self._stop.set()
        # dronecan's driver passes spin's timeout to python-can in ms (0.02 s -> 20 s): the receive
        # thread blocks until a frame arrives, so send it one (an id no handler wants)
        import can

        with can.Bus(interface="virtual", channel=self.channel) as waker:
            waker.send(can.Message(arbitration_id=0x1, data=b"", is_extended_id=True))
        self._thread.join()
        self.node.close()
        if self._error is not None:
            raise RuntimeError(f"DroneCAN listener's receive thread died: {self._error!r}") from self._error
