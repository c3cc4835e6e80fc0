"""The web viewer server (bridges/web/): bound to 127.0.0.1, bad ports refused in words, no orphan.

The browser side is tests/test_browser.py; here the server alone (the rerun program of the wheel).
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from bridges.web import WebViewer, WebViewerError
from bridges.web.server import port_is_free

ROOT = Path(__file__).resolve().parent.parent


def _port_pair() -> int:
    for _ in range(200):
        p = random.randrange(20000, 60000)
        if port_is_free("127.0.0.1", p) and port_is_free("127.0.0.1", p + 1):
            return p
    raise RuntimeError("no two free consecutive TCP ports")


@pytest.mark.parametrize("port", [0, -1, 65536, 1.5, True])
def test_a_bad_port_is_refused_with_the_range(port):
    with pytest.raises(WebViewerError, match=r"1\.\.65535"):
        WebViewer(port)


def test_a_port_in_use_is_refused_before_anything_starts():
    port = _port_pair()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port + 1))
        s.listen()
        with pytest.raises(WebViewerError, match=rf"gRPC port {port + 1} on 127.0.0.1 is in use"):
            WebViewer(port).start()


def _listening_pids(port: int) -> str:
    return subprocess.run(["ss", "-Hltnp", f"sport = :{port}"], capture_output=True, text=True).stdout


def test_serves_on_loopback_only_and_stops_with_its_port_freed():
    port = _port_pair()
    with WebViewer(port) as web:
        assert web.url == f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port + 1}%2Fproxy"
        page = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10).read().decode()
        assert "<html" in page.lower() and "rerun" in page.lower()  # the viewer's own page
        for p in (port, port + 1):
            lines = _listening_pids(p)
            if lines:  # ss present: the address is loopback, never 0.0.0.0 / [::]
                assert "127.0.0.1:" in lines and "0.0.0.0:" not in lines.split("127.0.0.1")[0]
        pid = web.pid
    assert port_is_free("127.0.0.1", port) and port_is_free("127.0.0.1", port + 1)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_the_server_dies_with_a_killed_simulator(tmp_path):
    """SIGKILL leaves no finally to run: the server must still go (PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("parent-death signal is Linux only")
    port = _port_pair()
    code = (
        "import sys, time; from bridges.web import WebViewer\n"
        f"w = WebViewer({port}).start(); print(w.pid, flush=True); time.sleep(120)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    try:
        child = int(proc.stdout.readline())
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(child, signal.SIGKILL)
            pytest.fail("the rerun web server outlived the killed simulator")
    finally:
        if proc.poll() is None:
            proc.kill()


def test_cli_refuses_bad_web_options_in_one_line(capsys):
    from sitl.cli import main

    assert main(["run", "hover", "--no-serve", "--duration", "1", "--web", "70000"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "sitl: --web port 70000: a TCP port must be an integer in 1..65535"
    port = _port_pair()
    args = [
        "run",
        "hover",
        "--no-serve",
        "--duration",
        "1",
        "--web",
        str(port),
        "--rerun-live",
        "rerun+http://127.0.0.1:1/proxy",
    ]
    assert main(args) == 2
    assert capsys.readouterr().err.strip().endswith("--web and --rerun-live: pick one live viewer")
    assert port_is_free("127.0.0.1", port)  # the viewer it had started is gone again
    assert main(["view", "--web", str(port), "/nonexistent.rrd"]) == 2
    assert capsys.readouterr().err.strip() == "sitl view: /nonexistent.rrd: no such recording"
