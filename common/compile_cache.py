"""Where the compiled kernels are cached, and the one-time "compiling" notice.

numba caches compiled functions on disk (``cache=True``); by default next to the sources, in
``__pycache__`` folders of the source tree (or of site-packages). :func:`default_cache_dir` is a
per-user cache folder instead; the jit switch (``common/jit.py``) sets ``NUMBA_CACHE_DIR`` to it
before numba is imported, unless the user set ``NUMBA_CACHE_DIR`` already (numba's own mechanism).
Imports nothing of the project (``common/``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

NOTICE_AFTER_S = 1.0  # [s] a warm cache loads faster than this: no notice then


def default_cache_dir() -> Path:
    """The platform's user cache folder for quadsitl's compiled kernels."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quadsitl" / "numba"


def set_default_numba_cache_dir() -> None:
    """``NUMBA_CACHE_DIR`` = :func:`default_cache_dir` unless set; call before ``import numba``."""
    if not os.environ.get("NUMBA_CACHE_DIR"):
        os.environ["NUMBA_CACHE_DIR"] = str(default_cache_dir())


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
