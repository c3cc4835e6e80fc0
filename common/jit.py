"""The one switch between compiled and plain-Python execution of the models.

Every model function is written once as plain Python over floats and numpy arrays and decorated
with :func:`njit`. With numba installed it is compiled (cached on disk, in a per-user folder keyed
on the project's sources: ``common/compile_cache.py``); with ``SITL_NO_JIT=1`` in
the environment, or without numba, the very same function runs as ordinary Python (slow, but
handy for debugging and coverage). The physics (``vehicle``, ``powertrain``), the message builders
and the autopilot's controllers all use this switch, so one environment variable turns all of
them off together.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

from common.compile_cache import set_default_numba_cache_dir

F = TypeVar("F", bound=Callable)

_CACHE_DIR = set_default_numba_cache_dir()  # before numba loads: never into the source tree

try:  # numba is a declared dependency; the fallback keeps the code importable without it
    import numba as _numba

    if _CACHE_DIR is not None and _numba.config.CACHE_DIR != _CACHE_DIR:  # numba was imported before us
        _numba.core.config.reload_config()
    from numba.core import types as _types
    from numba.core.registry import CPUDispatcher as _CPUDispatcher
except ImportError:  # pragma: no cover - exercised only on machines without numba
    _numba = None
    _CPUDispatcher = object

# no_cfunc_wrapper: numba builds a C-callable wrapper of every function for first-class function
# values (a jitted function passed as an argument), which nothing here does; 4-6 % of a cold compile
_OPTIONS = {"nopython": True, "boundscheck": None, "fastmath": False, "error_model": "numpy",
            "no_cfunc_wrapper": True}  # fmt: skip


class _Dispatcher(_CPUDispatcher):  # type: ignore[misc, valid-type]
    """numba's CPU dispatcher, but a call from another kernel is typed on the arguments' plain types.

    numba types a module constant or a ``True``/``False`` passed to a kernel as a literal
    (``Literal[int](3)``) and compiles one copy of the callee per distinct value: ``_fuse(..., ch)``
    of the EKF was compiled 5 times (once per innovation channel), ``pid_step`` once per integrator
    slot. Each copy costs a full typing and lowering on an empty cache (the EKF's copies were 60 % of
    its compile time). A call from Python is typed on plain types already (numba's own rule)."""

    def get_call_template(self, args: tuple, kws: dict) -> tuple:
        args = tuple(_types.unliteral(a) for a in args)
        kws = {k: _types.unliteral(v) for k, v in kws.items()}
        return super().get_call_template(args, kws)

JIT_ENABLED = _numba is not None and os.environ.get("SITL_NO_JIT", "") not in ("1", "true", "yes")


def njit(fn: F | None = None, *, signature: str | None = None) -> F | Callable[[F], F]:
    """Compile ``fn`` in nopython mode with an on-disk cache, or return it unchanged.

    ``@njit`` compiles one specialisation per distinct argument types seen. ``@njit(signature=...)``
    (a numba signature string) compiles that one only, at import, and converts the arguments to it:
    for a helper called from other kernels with module constants, which numba types as literals
    (``Literal[int](3)``), so each call site would otherwise compile a copy of its own (a cold
    start pays for each).
    """

    def compile_(f: F) -> F:
        if not JIT_ENABLED:
            return f
        disp = _Dispatcher(py_func=f, locals={}, targetoptions=dict(_OPTIONS))
        disp.enable_caching()
        if signature is not None:  # what numba.njit(signature) does
            from numba.core import typeinfer

            with typeinfer.register_dispatcher(disp):
                disp.compile(signature)
            disp.disable_compile()
        return disp  # type: ignore[return-value]

    return compile_ if fn is None else compile_(fn)
