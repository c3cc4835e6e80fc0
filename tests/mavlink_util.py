"""Helpers shared by the tests that talk MAVLink to a served vehicle (pymavlink, and MAVSDK over gRPC)."""

from __future__ import annotations

import asyncio
import os
import random
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (never the MAVLink defaults)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_free(kind: int, port: int) -> bool:
    """True when ``port`` (``kind``: socket.SOCK_STREAM or SOCK_DGRAM) on 127.0.0.1 can be bound now."""
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def px4_instance(count: int = 1) -> int:
    """A PX4 instance number N for a test (``--instance N``: TCP 4560+N, UDP 14280+N and 14030+N,
    for N .. N+count-1), never 0, with those ports free a moment ago.

    Under pytest-xdist each worker draws from its own slice of 40..189, so two tests running at
    once on different workers never pick the same instance.
    """
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw") or 0)
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    width = 150 // workers
    low = 40 + (worker % workers) * width
    for _ in range(100):
        n = low + random.randrange(width - count + 1)
        if all(port_free(socket.SOCK_STREAM, 4560 + n + i) and port_free(socket.SOCK_DGRAM, 14280 + n + i)
               and port_free(socket.SOCK_DGRAM, 14030 + n + i) for i in range(count)):  # fmt: skip
            return n
    raise RuntimeError(f"no free PX4 instance in {low}..{low + width - 1}")


def wait_for(
    conn: Any, type_: str, cond: Callable[[Any], bool] = lambda _m: True, timeout: float = 20.0
) -> Any:
    """The first ``type_`` message on ``conn`` for which ``cond`` holds, or None after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=type_, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


def reading_until(conn: Any, cond: Callable[[], bool], timeout: float) -> bool:
    """Read (and drop) what ``conn`` receives until ``cond()`` holds or ``timeout`` [s] passes; whether
    it held. A wait that sleeps instead lets a served vehicle's streams fill the socket's receive
    buffer (212,992 bytes here: full, with 446 datagrams dropped, after the 2-6 s climb of
    test_mavlink_edge at --speedup 5), and the kernel then drops the next COMMAND_ACK too."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() >= deadline:
            return False
        conn.recv_match(blocking=True, timeout=0.05)
    return True


def command_long(conn: Any, cmd: int, *params: float, target_system: int = 1, timeout: float = 10.0) -> Any:
    """Send COMMAND_LONG ``cmd`` to ``target_system``/1 (params padded with 0) and wait for its ACK."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(target_system, 1, cmd, 0, *p)
    return wait_for(
        conn, "COMMAND_ACK", lambda a: a.command == cmd and a.get_srcSystem() == target_system, timeout
    )


MAV_SYS_STATUS_PREARM_CHECK = 0x10000000


def wait_armable(conn: Any, timeout: float = 30.0) -> Any:
    """The first SYS_STATUS whose pre-arm check bit is healthy (what MAVSDK's ``health.is_armable``
    reads): a client arms once the vehicle says it may (the EKF aligned, a GPS fix), or None."""
    bit = MAV_SYS_STATUS_PREARM_CHECK
    return wait_for(conn, "SYS_STATUS", lambda m: m.onboard_control_sensors_health & bit, timeout)


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (a mavsdk_server's gRPC port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def poll_until(
    fn: Callable[[], Any],
    cond: Callable[[Any], bool],
    timeout: float,
    what: str,
    every: Callable[[Any], None] | None = None,
    period: float = 0.05,
) -> Any:
    """Poll ``fn()`` (a native MAVSDK getter returning the latest value) every ``period`` [s] until
    ``cond`` holds and return that value; ``every(value)`` sees each poll. AssertionError naming
    ``what`` and the last value after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = fn()
        if every is not None:
            every(last)
        if cond(last):
            return last
        time.sleep(period)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}; last value {last}")


def interrupt(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[Any, Any]:
    """Ctrl-C (SIGINT) to a simulator still running, then its (stdout, stderr). Killed after
    ``timeout_s`` [s], or when the wait itself is cut short (pytest-timeout): never left running,
    compiling on a core, after its test."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()
    except BaseException:
        proc.kill()
        proc.wait()
        raise


def stop_px4_and_simulator(
    px4: subprocess.Popen | None, sim: subprocess.Popen, work: Path
) -> tuple[str, str, str]:
    """End a PX4 SITL process (SIGTERM, killed after 20 s) and then the simulator (SIGINT, as Ctrl-C:
    its logs flushed; killed after 30 s); remove PX4's working folder ``work``. Returns the
    simulator's stdout and stderr and the tail-able text of ``work``/px4.log ("" when absent)."""
    if px4 is not None:
        px4.terminate()
        try:
            px4.wait(20)
        except subprocess.TimeoutExpired:
            px4.kill()
    sim_out, sim_err = interrupt(sim, 30.0)
    log = work / "px4.log"
    px4_log = log.read_text(errors="replace") if log.exists() else ""
    shutil.rmtree(work, ignore_errors=True)
    return sim_out, sim_err, px4_log


async def until(agen: Any, cond: Callable[[Any], bool], timeout: float) -> Any:
    """The first item of the async iterator ``agen`` (a MAVSDK stream) for which ``cond`` holds;
    ``asyncio.TimeoutError`` after ``timeout`` [s]."""

    async def run() -> Any:
        async for x in agen:
            if cond(x):
                return x

    return await asyncio.wait_for(run(), timeout)


async def mavsdk_connected(udp_port: int, grpc_port: int) -> Any:
    """A ``mavsdk_grpc.System`` listening on UDP ``udp_port`` (its server on ``grpc_port``), once it is
    connected and its global and home positions are OK (what the MAVSDK examples wait for)."""
    import mavsdk_grpc

    drone = mavsdk_grpc.System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")
    await until(drone.core.connection_state(), lambda s: s.is_connected, 60)
    await until(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 60)
    return drone
