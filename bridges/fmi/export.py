"""``sitl fmu export``: write the vehicle and its powertrain as an FMI 2.0 co-simulation FMU.

The FMU (built by pythonfmu, whose prebuilt FMI binaries ship in its wheel: nothing is compiled)
holds the slave :mod:`bridges.fmi.fmu_model`, the scenario the vehicle comes from with every
default written out (``resources/vehicle.toml``: airframe, fidelity, initial state, physics rate;
its input, autopilot and log sections are dropped) and a copy of the airframe file, so the FMU
does not depend on the files it was exported from. It runs in a Python that has quadsitl.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from sitl.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict

SLAVE = Path(__file__).with_name("fmu_model.py")
MODEL_IDENTIFIER = "QuadsitlVehicle"

# the vehicle an exported FMU starts as when no scenario is given: the default quad on the ground
# at home (it takes off when the throttles lift it)
DEFAULT_VEHICLE: dict[str, Any] = {
    "scenario": {"name": "vehicle", "airframe": "iris", "fidelity": 4, "seed": 0},
    "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
    "input": {"mode": "none", "armed": False},
}


def vehicle_scenario(
    scenario: str | Path | None = None, overrides: Mapping[str, object] | None = None
) -> Scenario:
    """The validated scenario whose vehicle is exported (``scenario`` a bundled name or a path)."""
    if scenario is None:
        from sitl.scenario import apply_overrides

        doc = apply_overrides(DEFAULT_VEHICLE, overrides or {}, label="fmu export")
        return scenario_from_dict(doc, label="fmu export")
    return load_scenario(scenario, overrides or None)


def vehicle_document(scenario: Scenario) -> dict[str, Any]:
    """The scenario document the FMU carries: the vehicle only, its airframe file beside it."""
    if scenario.powertrain.battery_fmu:
        raise ScenarioError(
            [f"fmu export: powertrain.battery_fmu = {scenario.powertrain.battery_fmu!r}: an exported vehicle "
             "carries the built-in pack only (an FMU inside an FMU is not supported)"]
        )  # fmt: skip
    doc = scenario.to_dict()
    doc["scenario"]["airframe"] = "airframe.toml"
    for section in ("autopilot", "log", "params", "controller"):
        doc.pop(section, None)
    doc["input"] = {"mode": "none", "armed": False}
    return doc


def export_fmu(scenario: Scenario, out: str | Path) -> Path:
    """Write the FMU of ``scenario``'s vehicle to ``out`` (a ``.fmu`` path); returns the path."""
    from pythonfmu import FmuBuilder

    out = Path(out)
    if out.suffix != ".fmu":
        raise ValueError(f"--out {out}: an FMU file name ends in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadsitl_fmu_") as tmp:
        work = Path(tmp)
        script = work / SLAVE.name
        shutil.copy2(SLAVE, script)
        shutil.copy2(scenario.airframe_path, work / "airframe.toml")
        (work / "vehicle.toml").write_bytes(tomli_w.dumps(vehicle_document(scenario)).encode())
        sys.modules.pop(script.stem, None)  # the builder imports the slave by its module name
        try:
            built = FmuBuilder.build_FMU(
                script,
                dest=out,
                project_files=[work / "airframe.toml", work / "vehicle.toml"],
                canHandleVariableCommunicationStepSize="true",
                canBeInstantiatedOnlyOncePerProcess="false",
            )
        finally:
            if str(work) in sys.path:
                sys.path.remove(str(work))  # the builder leaves the script's folder on sys.path
            sys.modules.pop(script.stem, None)
    return Path(built)
