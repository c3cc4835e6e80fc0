"""Where the compiled kernels are cached, and the one-time "compiling" notice.

numba caches compiled functions on disk (``cache=True``); by default next to the sources, in
``__pycache__`` folders of the source tree (or of site-packages). :func:`default_cache_dir` is a
per-user cache folder instead; the jit switch (``common/jit.py``) sets ``NUMBA_CACHE_DIR`` to it
before numba is imported, unless the user set ``NUMBA_CACHE_DIR`` already (numba's own mechanism).
The folder is keyed on the sources the kernels are built from (:func:`source_key`): numba checks
only the modification time of the compiled function's own file, not of the modules it inlined (the
kernel inlines powertrain, the embedded autopilot the kernel), so an edit of any of them must mean a
fresh cache, never a silently stale kernel. :data:`KEYED_SOURCES` are the files with jitted
functions and every project module they import, transitively (``tests/test_jit_cache.py`` checks
that it covers them); an edit elsewhere (the command line, the run loop, the bridges) keeps the
compiled kernels. Imports nothing of the project (``common/``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

NOTICE_AFTER_S = 1.0  # [s] a warm cache loads faster than this: no notice then


PROJECT_ROOT = Path(__file__).resolve().parent.parent
# the jitted code and all it imports (folders: every .py file in them)
KEYED_SOURCES = (
    "common", "vehicle", "powertrain", "sitl/autopilot",
    "sitl/__init__.py", "sitl/embedded.py", "sitl/messages.py", "sitl/scenario.py",
    "sitl/scenario_model.py", "sitl/scenario_rows.py", "sitl/scheduler.py", "sitl/simulation.py",
    "bridges/__init__.py", "bridges/px4/__init__.py", "bridges/px4/sensor_frames.py",
)  # fmt: skip
KEY_MARK = "QUADSITL_NUMBA_KEYED_DIR"  # NUMBA_CACHE_DIR set by us (not the user): a child recomputes


def source_key(root: Path = PROJECT_ROOT, sources: tuple[str, ...] = KEYED_SOURCES) -> str:
    """12 hex digits of the sha256 of the sorted relative paths and contents of the ``.py`` files
    of ``sources`` (files, and folders walked) under ``root`` (a few ms for the ~80 files; os.walk,
    not the slower Path.rglob)."""
    base = str(root)
    files: list[str] = []
    for src in sources:
        path = os.path.join(base, src)
        if src.endswith(".py"):
            files += [path] if os.path.exists(path) else []
            continue
        for folder, subdirs, names in os.walk(path):
            subdirs[:] = [d for d in subdirs if d != "__pycache__"]
            files += [os.path.join(folder, n) for n in names if n.endswith(".py")]
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(os.path.relpath(path, base).replace(os.sep, "/").encode() + b"\0")
        with open(path, "rb") as f:
            h.update(f.read() + b"\0")
    return h.hexdigest()[:12]


def default_cache_dir(key: str | None = None) -> Path:
    """The platform's user cache folder for quadsitl's compiled kernels of these sources
    (``<user cache>/quadsitl/numba/<source key>``)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quadsitl" / "numba" / (key or source_key())


def set_default_numba_cache_dir() -> str | None:
    """``NUMBA_CACHE_DIR`` = :func:`default_cache_dir` unless the user set it; call before
    ``import numba``. Returns the folder set, or None when the user's own is kept. A value this
    function set in a parent process (marked by :data:`KEY_MARK`) is recomputed: the child may
    run other sources."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and given != os.environ.get(KEY_MARK):
        return None
    path = str(default_cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = os.environ[KEY_MARK] = path
    return path


@contextlib.contextmanager
def compiling_notice(stream: object = None) -> Iterator[None]:
    """Say on stderr that the kernels are compiling when the block takes longer than a warm cache
    would (:data:`NOTICE_AFTER_S`): printed once, on a first run after install or an update."""
    out = stream if stream is not None else sys.stderr
    done = threading.Event()

    def notice() -> None:
        if not done.is_set():
            cache = os.environ.get("NUMBA_CACHE_DIR", "")
            out.write(f"sitl: compiling the simulation kernels (first run only; cache {cache}) ...\n")
            out.flush()

    timer = threading.Timer(NOTICE_AFTER_S, notice)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        done.set()
        timer.cancel()
