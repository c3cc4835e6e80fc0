"""MAVLink telemetry log (``.tlog``): every frame in and out, with its time.

The standard format that pymavlink (``mavutil.mavlink_connection(path)``, ``mavlogdump.py``),
MAVExplorer and QGroundControl read: a sequence of records, each an 8-byte big-endian unsigned
count of microseconds since the UNIX epoch followed by one raw MAVLink (1 or 2) frame, nothing
between records. Timestamps are wall-clock (that is what the readers expect); the frames carry
the simulation's own ``time_usec`` fields.

``TlogWriter`` is thread-safe (the GCS endpoint sends heartbeats from a thread of its own),
buffers in memory and writes through at least once a second and on :meth:`TlogWriter.close`: a
killed process loses at most the last second, and memory holds at most a second of frames.
The default stamp is taken under the writer's lock and never goes backwards (a wall clock stepped
back by NTP repeats the last stamp), so the records of all threads are in file order and in time
order at once, which is what the readers' time-based seeking and MAVExplorer's plots assume.
"""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

from common.shutdown import final_flush

_STAMP = struct.Struct(">Q")
FLUSH_PERIOD_S = 1.0


class TlogWriter:
    """Append MAVLink frames to a ``.tlog`` file. ``write`` may be called from any thread."""

    def __init__(self, path: str | Path, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames_written = 0
        self._file = self.path.open("wb")
        self._lock = threading.Lock()
        self._chunks: list[bytes] = []
        self._flush_period_s = flush_period_s
        self._closed = False
        self._last_us = 0
        self._stop = threading.Event()
        # a timer thread, so that a quiet link still reaches the disk within a second
        self._flusher = threading.Thread(target=self._flush_loop, name="tlog-flush", daemon=True)
        self._flusher.start()

    def write(self, frame: bytes | bytearray | memoryview, timestamp_us: int | None = None) -> None:
        """Record one raw MAVLink frame; ``timestamp_us`` [µs since the UNIX epoch] defaults to now."""
        data = bytes(frame)
        with self._lock:
            if self._closed:
                return
            if timestamp_us is None:
                now = time.time_ns() // 1000
                timestamp_us = now if now > self._last_us else self._last_us
            self._last_us = int(timestamp_us)
            self._chunks.append(_STAMP.pack(self._last_us) + data)
            self.frames_written += 1

    def flush(self) -> None:
        """Write the buffered records through to the file."""
        with self._lock:
            if self._closed:
                return
            if self._chunks:
                self._file.write(b"".join(self._chunks))
                self._chunks.clear()
            self._file.flush()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._flush_period_s):
            self.flush()

    def close(self) -> None:
        """Flush and close; safe to call more than once and from any thread (a stop signal meanwhile
        is ignored: :func:`common.shutdown.final_flush`)."""
        with final_flush():
            self._stop.set()
            if self._flusher is not threading.current_thread():
                self._flusher.join(timeout=2.0)
            with self._lock:
                if self._closed:
                    return
                self._closed = True
                if self._chunks:
                    self._file.write(b"".join(self._chunks))
                    self._chunks.clear()
                self._file.flush()
                self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
