"""The autopilot's compile switch: the one in :mod:`sitl.jit` (numba ``njit`` or plain Python).

``sitl/`` keeps its own copy of ``powertrain.jit`` because the autopilot must not import
``powertrain/`` or ``vehicle/`` (layering, docs/ARCHITECTURE.md); this name stays so the
autopilot's modules read ``from sitl.autopilot.jit import njit``.
"""

from sitl.jit import JIT_ENABLED, njit

__all__ = ["JIT_ENABLED", "njit"]
