"""The load-time check of the FMUs a scenario imports (registered in ``sitl.scenario.LOAD_CHECKS``)."""

from __future__ import annotations

from typing import Any

from bridges.fmi.import_battery import battery_config, check_battery_fmu
from bridges.fmi.import_controller import check_controller_fmu
from sitl.scenario import ScenarioError


def scenario_fmu_problems(scenario: Any) -> list[str]:
    """Every problem of the FMUs a scenario imports (battery, controller), one line each.

    Registered in ``sitl.scenario.LOAD_CHECKS`` (bridges/fmi/__init__.py), so a wrong file, name,
    unit or causality is a load error (exit 2) before anything runs; the importers check again when
    they open the FMU.
    """
    if not (scenario.powertrain.battery_fmu or scenario.controller.fmu):
        return []
    problems: list[str] = []
    for wanted, check in (
        (scenario.powertrain.battery_fmu, lambda: check_battery_fmu(battery_config(scenario))),
        (scenario.controller.fmu, lambda: check_controller_fmu(scenario)),
    ):
        if not wanted:
            continue
        try:
            import fmpy  # noqa: F401
        except ImportError:
            return ["importing an FMU needs FMPy (pip install 'quadsitl[fmi]')"]
        try:
            check()
        except ScenarioError as exc:
            problems.extend(exc.errors)
    return problems
