"""Open an FMU with FMPy and check its variables against what a scenario maps onto them.

Every problem is one line naming the scenario field, the FMU variable and what was expected
(name, causality, unit), collected and raised together as a :class:`~sitl.scenario.ScenarioError`
at load time, so ``sitl`` exits 2 before anything runs.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sitl.scenario import ScenarioError


@dataclass(frozen=True)
class Port:
    """One mapped variable: scenario field, FMU variable name, expected causality and units."""

    field: str  # dotted scenario path that names the variable, for messages
    name: str  # the FMU variable
    causality: str  # "input" | "output" | "parameter"
    units: tuple[str, ...]  # accepted unit spellings; () = any (a unit-less quantity)


def _unit(variable: Any) -> str:
    unit = getattr(variable, "unit", None)
    if not unit and getattr(variable, "declaredType", None) is not None:
        unit = getattr(variable.declaredType, "unit", None)
    return unit or ""


def read_description(path: Path, field: str) -> Any:
    """FMPy's model description of the FMI 2.0 co-simulation FMU at ``path`` (or ScenarioError)."""
    from fmpy import read_model_description

    if not path.is_file():
        raise ScenarioError([f"{field} = {str(path)!r} is not an existing file"])
    try:
        md = read_model_description(str(path), validate=True)
    except Exception as exc:  # FMPy raises plain Exceptions for unreadable/invalid archives
        problems = getattr(exc, "problems", None) or str(exc).strip().splitlines() or [type(exc).__name__]
        first = problems[0] + (f" and {len(problems) - 1} more" if len(problems) > 1 else "")
        raise ScenarioError([f"{field} = {str(path)!r} is not a valid FMU ({first})"]) from None
    if md.fmiVersion != "2.0":
        raise ScenarioError(
            [f"{field} = {str(path)!r} is FMI {md.fmiVersion}; only FMI 2.0 FMUs are imported"]
        )
    if md.coSimulation is None:
        raise ScenarioError([f"{field} = {str(path)!r} has no co-simulation interface (model exchange only)"])
    return md


def check_ports(md: Any, ports: Sequence[Port], fmu_label: str) -> list[str]:
    """One message per port whose variable is missing, of another causality or unit, or not Real."""
    by_name = {v.name: v for v in md.modelVariables}
    errors = []
    for port in ports:
        v = by_name.get(port.name)
        if v is None:
            same = sorted(n for n, x in by_name.items() if x.causality == port.causality)
            errors.append(
                f"{port.field} = {port.name!r} names no variable of {fmu_label} "
                f"(its {port.causality}s: {', '.join(same) or 'none'})"
            )
            continue
        if v.causality != port.causality:
            errors.append(
                f"{port.field} = {port.name!r} is an {v.causality} of {fmu_label}, "
                f"expected an {port.causality}"
            )
            continue  # one problem per variable: its unit is beside the point then
        if v.type != "Real":
            errors.append(f"{port.field} = {port.name!r} is {v.type} in {fmu_label}, expected Real")
        unit = _unit(v)
        if port.units and unit not in port.units:
            allowed = " or ".join(repr(u) for u in port.units)
            errors.append(
                f"{port.field} = {port.name!r} has unit {unit!r} in {fmu_label}, expected {allowed}"
            )
    return errors


def check_start_values(md: Any, values: Mapping[str, float], field: str, fmu_label: str) -> list[str]:
    """Start values may be given only to parameters (and inputs) of type Real that exist."""
    by_name = {v.name: v for v in md.modelVariables}
    errors = []
    for name in values:
        v = by_name.get(name)
        if v is None:
            errors.append(f"{field}.{name} names no variable of {fmu_label}")
        elif v.causality not in ("parameter", "input") or v.type != "Real":
            errors.append(
                f"{field}.{name} is a {v.type} {v.causality} of {fmu_label}, expected a Real parameter"
            )
    return errors


def unit_of(md: Any, name: str) -> str:
    """The declared unit of variable ``name`` (``""`` when none)."""
    return next(_unit(v) for v in md.modelVariables if v.name == name)


class CoSimulation:
    """A running FMI 2.0 co-simulation instance (FMPy), addressed by variable name."""

    def __init__(self, path: Path, md: Any, instance_name: str) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self._unzipped = extract(str(path))
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.fmu.instantiate()
        self._open = True

    def references(self, names: Sequence[str]) -> list[int]:
        return [self.refs[n] for n in names]

    def initialize(self, start_values: Mapping[str, float], start_time_s: float = 0.0) -> None:
        """Set parameters, initialize at ``start_time_s`` [s]."""
        self.fmu.setupExperiment(startTime=start_time_s)
        if start_values:
            self.fmu.setReal(self.references(list(start_values)), [float(v) for v in start_values.values()])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self) -> None:
        """Terminate and free the instance, delete the extracted files (idempotent)."""
        if not self._open:
            return
        self._open = False
        try:
            self.fmu.terminate()
        finally:
            # free the instance but keep its binary loaded: unloading a pythonfmu binary inside a
            # live Python corrupts the heap at exit now and then (pythonfmu issue #228), and FMUs
            # that do not pin themselves (slave_support.pin_binary) are common
            self.fmu.fmi2FreeInstance(self.fmu.component)
            shutil.rmtree(self._unzipped, ignore_errors=True)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
