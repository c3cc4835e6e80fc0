"""``sitl view PATH.rrd``: open a recording in the rerun viewer, or say clearly why it cannot."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from bridges.rerun.recorder import has_display


class ViewerError(RuntimeError):
    """The recording cannot be shown (no file, no viewer, no display)."""


def rerun_executable() -> str:
    """The ``rerun`` executable of the installed rerun-sdk (next to this Python first, then PATH)."""
    cand = Path(sys.executable).parent / "rerun"
    if cand.exists():
        return str(cand)
    exe = shutil.which("rerun")
    if exe is None:
        raise ViewerError("the rerun viewer is not installed (pip install 'quadsitl[telemetry]')")
    return exe


def rerun_binary() -> str:
    """The ``rerun`` program itself, not the ``bin/rerun`` Python wrapper that runs it as a child
    (a signal to the wrapper would orphan the program): ``RERUN_CLI_PATH`` when set, as the
    wrapper honours it, else the executable inside the ``rerun_cli`` package of the wheel."""
    import importlib.util
    import os

    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if exe.is_file():
            return str(exe)
    return rerun_executable()


def viewer_command(path: Path) -> list[str]:
    """The command that opens ``path``: the ``rerun`` executable of the installed rerun-sdk."""
    return [rerun_executable(), str(path)]


def open_recording(path: str | Path, wait: bool = False) -> subprocess.Popen[bytes]:
    """Start the viewer on ``path`` (detached unless ``wait``); :class:`ViewerError` when it cannot."""
    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"{path}: no such recording")
    if not has_display():
        raise ViewerError(
            f"no display to open the viewer on (DISPLAY/WAYLAND_DISPLAY unset); copy {path} to a machine "
            "with a screen and run `rerun` there, or `rerun --web-viewer` here and open it in a browser"
        )
    cmd = viewer_command(path)
    try:
        proc = subprocess.Popen(cmd, start_new_session=not wait)
    except OSError as exc:
        raise ViewerError(f"cannot start {cmd[0]}: {exc}") from exc
    if wait:
        proc.wait()
    return proc
