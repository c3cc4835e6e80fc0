"""LOG_REQUEST_LIST / LOG_REQUEST_DATA with MAVSDK's classic API as its logfile_download.py example:
``get_entries`` then ``download_log_file`` of the run's log, byte for byte; and the honest empty
list of a run without logs (it used to time out after 45 s). x2 real time, free non-default ports.
"""

from __future__ import annotations

import asyncio
import socket

import pytest

mavsdk = pytest.importorskip("mavsdk_grpc")

from sitl.run_loop import ServedVehicle  # noqa: E402


def _free(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _download(udp_port: int, grpc_port: int, dest) -> dict:
    drone = mavsdk.System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    from mavsdk_grpc.log_files import LogFilesError

    try:
        entries = await asyncio.wait_for(drone.log_files.get_entries(), 20)
    except LogFilesError as exc:  # MAVSDK's answer to an empty list (LOG_ENTRY num_logs 0)
        return {"entries": [], "result": str(exc._result.result)}
    out = {"entries": [(e.id, e.size_bytes) for e in entries]}
    if entries:
        async for progress in drone.log_files.download_log_file(entries[0], str(dest)):
            if progress.progress >= 1.0:
                break
    return out


@pytest.mark.timeout(120)
@pytest.mark.parametrize("with_log", [False, True])
def test_mavsdk_log_list_and_download(tmp_path, with_log):
    log = tmp_path / "run.csv"
    log.write_bytes(b"t,alt\n" + b"".join(f"{k},{k * 0.1:.1f}\n".encode() for k in range(400)))
    udp_port, grpc_port = _free(), _free(socket.SOCK_STREAM)
    dest = tmp_path / "downloaded.csv"
    with ServedVehicle([f"udpout://127.0.0.1:{udp_port}"], speedup=2) as v:
        if with_log:
            v.endpoint.log_files = [log]
        out = asyncio.run(_download(udp_port, grpc_port, dest))
    assert v.error is None
    if not with_log:
        assert out == {"entries": [], "result": "NO_LOGFILES"}  # answered at once: no logs in this run
        return
    assert out["entries"] == [(0, log.stat().st_size)] or out["entries"] == [(1, log.stat().st_size)]
    assert dest.read_bytes() == log.read_bytes()
