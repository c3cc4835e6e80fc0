"""What machine a benchmark ran on, printed beside its figures."""

from __future__ import annotations

import os
import platform
import sys


def cpu_name() -> str:
    """The CPU model name (from /proc/cpuinfo on Linux), or the platform's processor string."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """One line: CPU, core count, OS, Python and numba versions."""
    try:
        import numba

        nb = numba.__version__
    except ImportError:
        nb = "absent"
    return (
        f"machine: {cpu_name()} ({os.cpu_count()} cores, {platform.system()} {platform.machine()}), "
        f"Python {sys.version.split()[0]}, numba {nb}"
    )
