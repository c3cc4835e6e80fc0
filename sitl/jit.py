"""The compile switch of ``sitl/`` code on the hot path (message builders): numba ``njit`` or plain Python.

Same semantics as ``powertrain.jit`` (on-disk cache; ``SITL_NO_JIT=1`` runs the very same functions as
Python). Duplicated because ``sitl/messages.py`` is imported by the embedded autopilot, which must not
depend on ``powertrain/`` or ``vehicle/`` (layering, docs/ARCHITECTURE.md), and importing
``sitl.autopilot.jit`` from here would be circular.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

try:  # numba is a declared dependency; the fallback keeps the code importable without it
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

JIT_ENABLED = _numba is not None and os.environ.get("SITL_NO_JIT", "") not in ("1", "true", "yes")


def njit(fn: F) -> F:
    """Compile ``fn`` in nopython mode with an on-disk cache, or return it unchanged."""
    if not JIT_ENABLED:
        return fn
    return _numba.njit(cache=True, fastmath=False, error_model="numpy")(fn)
