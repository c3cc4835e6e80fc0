"""Stopping on a signal without losing a log: the first SIGINT/SIGTERM stops, the rest wait.

:func:`on_stop_signal` is the handler ``sitl`` installs for SIGINT and SIGTERM. The first signal
raises ``KeyboardInterrupt`` in the main thread (the run ends, its ``finally`` blocks close the
logs). Any later signal, and any signal while a :func:`final_flush` block runs (a log being closed,
the JSON summary being written), is ignored with one line on stderr: a second Ctrl-C during the
final flush used to interrupt it and lose the Parquet log. SIGKILL still ends the process at once;
the logs are written so that it loses at most their last seconds.

A signal raises where the main thread happens to be; a step that must not be cut in half (a block
of log rows written *and* counted: cut between the two, the summary said 0 rows of a log that had
200) runs in a :func:`deferred_stop` block, and the stop is raised when that block ends.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class _State:
    stopping = False  # a stop signal has been taken
    flushing = 0  # final_flush blocks running (any thread)
    told = False  # the 'signal ignored' line has been written
    deferring = 0  # deferred_stop blocks running in the main thread (where the handler raises)
    pending = False  # a stop taken inside one, raised when the outermost one ends
    lock = threading.Lock()


def stopping() -> bool:
    """True once a stop signal has been taken."""
    return _State.stopping


@contextmanager
def final_flush() -> Iterator[None]:
    """A block that must run to its end: stop signals meanwhile are ignored."""
    with _State.lock:
        _State.flushing += 1
    try:
        yield
    finally:
        with _State.lock:
            _State.flushing -= 1


@contextmanager
def deferred_stop() -> Iterator[None]:
    """A step that must end whole (written and counted): a stop signal meanwhile is taken, and its
    KeyboardInterrupt raised when the block ends. Only the main thread defers (signals are handled
    there); in any other thread this is a plain block."""
    if threading.get_ident() != threading.main_thread().ident:
        yield
        return
    _State.deferring += 1
    try:
        yield
    finally:
        _State.deferring -= 1
    if _State.pending and not _State.deferring:
        _State.pending = False
        raise KeyboardInterrupt


def on_stop_signal(signum: int, _frame: object) -> None:
    """The SIGINT/SIGTERM handler: stop once (KeyboardInterrupt); never interrupt a final flush."""
    if _State.stopping or _State.flushing:
        if not _State.told:  # once: a burst of signals must not flood stderr (or block on a full pipe)
            _State.told = True
            # os.write, not print: a handler that prints while the main thread is printing raises
            # "reentrant call" inside the very flush it is meant to protect
            msg = f"sitl: signal {signum} ignored: writing the logs (SIGKILL loses their last seconds)\n"
            try:
                os.write(sys.stderr.fileno(), msg.encode())
            except (OSError, ValueError):
                pass
        return
    _State.stopping = True
    if _State.deferring:
        _State.pending = True  # raised at the end of the deferred_stop block
        return
    raise KeyboardInterrupt


def reset() -> None:
    """Forget a taken stop signal (tests; a program that runs again after an interrupt)."""
    _State.stopping = False
    _State.told = False
    _State.pending = False
