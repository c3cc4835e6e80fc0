"""Serve rerun's web viewer on 127.0.0.1: the live run (or a recording) in a browser.

One child process, the ``rerun`` executable of the installed rerun-sdk wheel (the web viewer's
HTML/JS/Wasm are built into it), started as ``rerun --serve-web --bind 127.0.0.1``. It hosts:

* an HTTP server on ``web_port`` with the viewer, and
* a gRPC server on ``grpc_port`` (default ``web_port + 1``) that the run's
  :class:`~bridges.rerun.recorder.RerunRecorder` streams into (``live=grpc_url``) and the viewer in
  the browser reads from.

The gRPC server keeps what it was sent (up to ``memory_limit``), so a browser that connects late,
closes, or reloads gets the whole flight again, and it keeps serving after the run has ended.

Why a child process and not ``rerun.serve_web_viewer``: in rerun-sdk 0.41 the Python function
binds the HTTP server to 0.0.0.0 with no way to narrow it; the ``rerun`` executable takes
``--bind``. Both servers listen on ``host`` only (127.0.0.1 by default): open the viewer from
another machine through an SSH tunnel of both ports (README).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections import deque
from pathlib import Path
from threading import Thread
from typing import IO, Any
from urllib.parse import quote

from bridges.rerun.viewer import ViewerError, rerun_binary

DEFAULT_WEB_PORT = 9090  # rerun's own default for its web viewer
DEFAULT_HOST = "127.0.0.1"
# the gRPC server's buffer for late viewers: a 50 Hz recording is ~10 MB per simulated hour
DEFAULT_MEMORY_LIMIT = "1GB"
START_TIMEOUT_S = 30.0


class WebViewerError(RuntimeError):
    """The web viewer cannot be served (bad port, port in use, no rerun executable, it died)."""


def check_port(name: str, port: Any) -> int:
    """``port`` as an int in 1..65535, or :class:`WebViewerError` naming ``name`` and the range."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise WebViewerError(f"{name} {port!r}: a TCP port must be an integer in 1..65535")
    return port


def port_is_free(host: str, port: int) -> bool:
    """Whether a TCP server can listen on ``host:port`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _accepts(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the simulator dies (even by SIGKILL), so a
    crashed run never leaves a server holding the ports."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: close() still ends it on every normal exit


class WebViewer:
    """The ``rerun --serve-web`` child process: start it, give its URLs, stop it.

    ``recording``: an ``.rrd`` file to serve (``sitl view --web``); ``None`` to serve whatever a
    recorder streams to :attr:`grpc_url` (``sitl run --web``). Use as a context manager or call
    :meth:`start` and :meth:`close`.
    """

    def __init__(
        self,
        web_port: int = DEFAULT_WEB_PORT,
        grpc_port: int | None = None,
        host: str = DEFAULT_HOST,
        recording: str | Path | None = None,
        memory_limit: str = DEFAULT_MEMORY_LIMIT,
    ) -> None:
        self.web_port = check_port("--web port", web_port)
        self.grpc_port = check_port("gRPC port", web_port + 1 if grpc_port is None else grpc_port)
        if self.grpc_port == self.web_port:
            raise WebViewerError(f"gRPC port {self.grpc_port}: must differ from the web port")
        self.host = host
        self.recording = Path(recording) if recording is not None else None
        if self.recording is not None and not self.recording.is_file():
            raise WebViewerError(f"{self.recording}: no such recording")
        self.memory_limit = memory_limit
        self._proc: subprocess.Popen[bytes] | None = None
        self._output: deque[str] = deque(maxlen=30)

    # --- addresses ------------------------------------------------------------------------------
    @property
    def grpc_url(self) -> str:
        """Where a recorder streams to (``RerunRecorder(live=...)``)."""
        return f"rerun+http://{self.host}:{self.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """What to open in a browser: the viewer, told which gRPC server to read."""
        return f"http://{self.host}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def command(self) -> list[str]:
        """The ``rerun`` command line of the server."""
        try:
            exe = rerun_binary()
        except ViewerError as exc:
            raise WebViewerError(str(exc)) from exc
        cmd = [
            exe,
            "--serve-web",
            "--bind",
            self.host,
            "--port",
            str(self.grpc_port),
            "--web-viewer-port",
            str(self.web_port),
            "--server-memory-limit",
            self.memory_limit,
        ]
        if self.recording is not None:
            cmd.append(str(self.recording))
        return cmd

    # --- lifetime -------------------------------------------------------------------------------
    def start(self, timeout_s: float = START_TIMEOUT_S) -> WebViewer:
        """Start the server and wait until both ports accept connections."""
        if self._proc is not None:
            return self
        for name, port in (("--web port", self.web_port), ("gRPC port", self.grpc_port)):
            if not port_is_free(self.host, port):
                raise WebViewerError(
                    f"{name} {port} on {self.host} is in use; pick another with --web PORT "
                    f"(the gRPC server takes PORT+1)"
                )
        cmd = self.command()
        env = dict(os.environ)
        env.setdefault("RUST_LOG", "warn")  # rerun's INFO lines would interleave with the summary
        try:
            self._proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                env=env,
                preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,  # noqa: PLW1509
            )
        except OSError as exc:
            raise WebViewerError(f"cannot start {cmd[0]}: {exc}") from exc
        assert self._proc.stdout is not None
        Thread(target=self._drain, args=(self._proc.stdout,), daemon=True, name="rerun-web-output").start()
        deadline = time.monotonic() + timeout_s
        while True:
            if self._proc.poll() is not None:
                tail = " | ".join(self._output) or "no output"
                self._proc = None
                raise WebViewerError(f"the rerun web viewer exited at start: {tail}")
            if _accepts(self.host, self.web_port) and _accepts(self.host, self.grpc_port):
                return self
            if time.monotonic() > deadline:
                self.close()
                raise WebViewerError(f"the rerun web viewer did not listen within {timeout_s:g} s")
            time.sleep(0.1)

    def _drain(self, stream: IO[bytes]) -> None:
        for line in stream:  # keep the pipe from filling; the last lines explain a failure
            self._output.append(line.decode(errors="replace").rstrip())

    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def wait_forever(self) -> None:
        """Block until Ctrl-C / SIGTERM (KeyboardInterrupt, see ``install_stop_signals``) or until
        the server exits."""
        with contextlib.suppress(KeyboardInterrupt):
            while self.running():
                time.sleep(0.2)

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout_s``); idempotent."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def __enter__(self) -> WebViewer:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.close()
