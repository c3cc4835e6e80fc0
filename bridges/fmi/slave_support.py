"""What pythonfmu's modelDescription.xml lacks for FMI 2.0 validity: units and initial unknowns.

pythonfmu writes ``<Real start=.../>`` without ``unit``/``min``/``max`` and no ``UnitDefinitions``
or ``ModelStructure/InitialUnknowns``; FMPy's validator then rejects the FMU. A slave declares its
Reals with :class:`RealWithUnit` and returns ``complete_model_description(super().to_xml(...))``
from its ``to_xml``. Used by the exported vehicle (``fmu_model.py``) and the tests' model FMUs.
"""

from __future__ import annotations

from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Real

# SI base-unit exponents (and factor/offset) of every unit a quadsitl FMU may declare
BASE_UNITS: dict[str, dict[str, float]] = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "kg": {"kg": 1},
    "K": {"K": 1},
    "degC": {"K": 1, "offset": 273.15},
    "A": {"A": 1},
    "mA": {"A": 1, "factor": 0.001},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "C": {"A": 1, "s": 1},
    "ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "s": {"s": 1},
    "hPa": {"kg": 1, "m": -1, "s": -2, "factor": 100.0},
    "G": {"kg": 1, "s": -2, "A": -1, "factor": 1e-4},  # gauss
}


class RealWithUnit(Real):
    """pythonfmu's Real with the ``unit``/``min``/``max`` attributes FMI 2.0 allows on it."""

    def __init__(
        self, name: str, unit: str, minimum: float | None = None, maximum: float | None = None, **kw: Any
    ) -> None:
        super().__init__(name, **kw)
        if unit not in BASE_UNITS:
            raise ValueError(f"variable {name}: unit {unit!r} is not in bridges.fmi.slave_support.BASE_UNITS")
        self._extra = {"unit": unit, "min": minimum, "max": maximum}

    @property
    def unit(self) -> str:
        return str(self._extra["unit"])

    def to_xml(self) -> Element:
        node = super().to_xml()
        real = node.find("Real")
        for key, value in self._extra.items():
            if value is not None:
                real.set(key, value if isinstance(value, str) else f"{value:.16g}")
        return node


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def complete_model_description(root: Element, variables: Any) -> Element:
    """Add UnitDefinitions (every unit of ``variables``) and InitialUnknowns (every output) to ``root``."""
    units = Element("UnitDefinitions")
    used = sorted({v.unit for v in variables if isinstance(v, RealWithUnit)})
    for name in used:
        unit = SubElement(units, "Unit", {"name": name})
        SubElement(unit, "BaseUnit", {k: _fmt(e) for k, e in BASE_UNITS[name].items()})
    if used:
        cosim = root.find("CoSimulation")
        root.insert(list(root).index(cosim) + 1, units)
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    if outputs is not None:
        initial = SubElement(structure, "InitialUnknowns")
        for unknown in outputs:
            SubElement(initial, "Unknown", {"index": unknown.get("index")})
    return root


def pin_binary(resources: str | None, model_identifier: str) -> None:
    """Keep this FMU's pythonfmu binary loaded until the process exits.

    Tools unload an FMU's binary after ``fmi2FreeInstance`` (FMPy's ``freeInstance`` calls
    ``dlclose``); unloading pythonfmu's binary inside a running Python tears down interpreter state
    it shares with the host and corrupts the heap at exit, now and then (pythonfmu issue #228:
    "free(): corrupted unsorted chunks"). Reopening it with ``RTLD_NODELETE`` makes that ``dlclose``
    a no-op; a second instance or a reload finds the same library. Linux only (elsewhere: nothing).
    """
    import ctypes
    import os
    from pathlib import Path

    nodelete = getattr(os, "RTLD_NODELETE", None)
    noload = getattr(os, "RTLD_NOLOAD", None)
    if resources is None or nodelete is None or noload is None:
        return
    binary = Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"
    if binary.is_file():
        try:
            ctypes.CDLL(str(binary), mode=noload | nodelete | os.RTLD_NOW)
        except OSError:  # not loaded from there (a tool that copies binaries): nothing to pin
            pass
