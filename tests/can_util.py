"""A DroneCAN listener node for the CAN tests: a second node on a python-can virtual channel."""

from __future__ import annotations

import threading
import time

import dronecan
from dronecan.driver.python_can import PythonCAN


class Listener:
    """A dronecan node on a virtual channel, spun in a thread, collecting messages.

    ``got["bat"]``, ``got["esc"]`` and ``got["status"]`` hold the received transfer events
    (``event.message`` is the decoded message).
    """

    def __init__(self, channel: str) -> None:
        self.node = dronecan.node.Node(PythonCAN(channel, bustype="virtual", bitrate=1_000_000), node_id=100)
        self.got: dict[str, list] = {"bat": [], "esc": [], "status": []}
        eq = dronecan.uavcan.equipment
        self.node.add_handler(eq.power.BatteryInfo, lambda e: self.got["bat"].append(e))
        self.node.add_handler(eq.esc.Status, lambda e: self.got["esc"].append(e))
        self.node.add_handler(dronecan.uavcan.protocol.NodeStatus, lambda e: self.got["status"].append(e))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.node.spin(0.02)

    def close(self, expect_esc: int, timeout_s: float = 20.0) -> None:
        """Wait (bounded) until ``expect_esc`` esc.Status messages arrived, then stop the node."""
        t_end = time.monotonic() + timeout_s
        while len(self.got["esc"]) < expect_esc and time.monotonic() < t_end:
            time.sleep(0.05)
        self._stop.set()
        self._thread.join()
        self.node.close()
