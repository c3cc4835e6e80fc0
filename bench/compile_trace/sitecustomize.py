"""Compile trace of every Python process that loads numba (``bench/first_ready.py --phases``).

Put this folder first on PYTHONPATH and set ``QUADSITL_COMPILE_TRACE`` to a folder: each process
writes ``trace-<pid>.json`` there at exit, with its start and end (wall clock, s since the epoch),
its CPU time [s], and one record per numba compile (numba's event API, ``numba:compile``): the
function, its argument types, start, duration and exclusive duration (minus the compiles nested in
it), thread, nesting depth. Loaded by Python's ``site`` module; does nothing without the variable.
"""

import atexit
import importlib.machinery
import json
import os
import resource
import sys
import threading
import time

_OUT = os.environ.get("QUADSITL_COMPILE_TRACE")
if _OUT:
    _T0 = time.time()
    _records: list = []
    _stacks = threading.local()

    def _install(ev) -> None:
        class Listener(ev.Listener):
            def on_start(self, event):
                stack = getattr(_stacks, "s", None)
                if stack is None:
                    stack = _stacks.s = []
                stack.append([time.time(), 0.0])

            def on_end(self, event):
                stack = _stacks.s
                t0, nested = stack.pop()
                dur = time.time() - t0
                fn = event.data["dispatcher"].py_func
                name = f"{fn.__module__}.{fn.__qualname__}"
                _records.append({"name": name, "args": str(event.data["args"])[:300], "t0": t0,
                                 "dur": dur, "excl": dur - nested, "depth": len(stack),
                                 "thread": threading.current_thread().name})  # fmt: skip
                if stack:
                    stack[-1][1] += dur

        ev.register("numba:compile", Listener())

    class _Finder:  # installs the listener right after numba.core.event is imported
        def find_spec(self, name, path=None, target=None):
            if name != "numba.core.event":
                return None
            sys.meta_path.remove(self)
            spec = importlib.machinery.PathFinder.find_spec(name, path)
            run = spec.loader.exec_module

            def exec_module(module):
                run(module)
                _install(module)

            spec.loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, _Finder())

    def _dump() -> None:
        ru = resource.getrusage(resource.RUSAGE_SELF)
        with open(os.path.join(_OUT, f"trace-{os.getpid()}.json"), "w") as f:
            json.dump({"pid": os.getpid(), "argv": sys.argv, "start": _T0, "end": time.time(),
                       "cpu_s": ru.ru_utime + ru.ru_stime, "compiles": _records}, f)  # fmt: skip

    atexit.register(_dump)
