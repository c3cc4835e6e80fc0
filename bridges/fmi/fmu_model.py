"""The slave of the exported vehicle FMU (pythonfmu): the simulator's vehicle, stepped by FMI.

This file is copied into the FMU (``resources/fmu_model.py``) next to ``vehicle.toml`` (the
scenario the vehicle was exported from: airframe, fidelity, initial state, physics rate) and
``airframe.toml``. It runs in the importing tool's Python, which must have quadsitl installed
(``pip install quadsitl``): the FMU steps the very kernel ``sitl run`` steps, through
:class:`sitl.simulation.Simulation`, so a throttle schedule flown through FMI gives the same
numbers as ``sitl run`` of the same schedule.

A communication step must be a whole number of physics steps (checked in ``do_step``: an error
status and a log line otherwise). The outputs are the noise-free truth; the inputs are held over
each communication step (zero-order hold).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer
from pythonfmu.enums import Fmi2Status

from bridges.fmi.slave_support import RealWithUnit, complete_model_description, pin_binary
from bridges.fmi.variables import ALL, FmuVariable
from sitl.scenario import scenario_from_dict
from sitl.simulation import Simulation
from vehicle.layout import AUX, PARAM, STATE
from vehicle.model import set_mass_properties

_OFFSETS = {"x": STATE, "aux": AUX, "p": PARAM}
_CAUSALITY = {
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "parameter": Fmi2Causality.parameter,
}
_INPUT_NAMES = tuple(v.name for v in ALL if v.causality == "input")
# a communication point may carry float noise (FMPy adds up step sizes): tolerated up to 1 ns
_TIME_TOLERANCE_US = 1e-3


class QuadsitlVehicle(Fmi2Slave):
    """The quadrotor and its powertrain (quadsitl), FMI 2.0 co-simulation."""

    author = "quadsitl"
    description = (
        "Quadrotor with its electric power system (battery, ESCs, DC motors, rotors, DC/DC converter) "
        "from quadsitl; inputs throttle_0..3 in PX4 motor order; steps the simulator's compiled kernel"
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        pin_binary(self.resources, type(self).__name__)
        res = Path(self.resources)
        self._doc_path = res / "vehicle.toml"
        self._doc = tomllib.loads(self._doc_path.read_text(encoding="utf-8"))
        self._values: dict[str, float] = {}
        self._sim: Simulation | None = None
        self._start_us = 0
        self._payload = 0.0
        for v in ALL:
            self._values[v.name] = v.start if v.start is not None else 0.0
        self._values["initial_soc"] = float(self._doc.get("powertrain", {}).get("initial_soc", 1.0))
        self._values["seed"] = int(self._doc.get("scenario", {}).get("seed", 0))
        for v in ALL:
            self.register_variable(self._variable(v))
        self._build()
        dt = self._sim.physics_dt_us
        self.log(f"vehicle {self._doc['scenario'].get('name', '')}: physics step {dt} us", Fmi2Status.ok)

    # --- interface
    def _variable(self, v: FmuVariable) -> Any:
        getter = self._getter(v)
        setter = None if v.causality == "output" else (lambda value, n=v.name: self._set(n, value))
        kw: dict[str, Any] = {"causality": _CAUSALITY[v.causality], "description": v.description}
        if v.causality == "parameter":
            kw["variability"] = Fmi2Variability.fixed
        elif v.causality == "input":
            kw["variability"] = Fmi2Variability.continuous
        if v.integer:
            return Integer(v.name, getter=getter, setter=setter, **kw)
        return RealWithUnit(v.name, v.unit, v.minimum, v.maximum, getter=getter, setter=setter, **kw)

    def _getter(self, v: FmuVariable) -> Any:
        if v.causality != "output":
            return lambda n=v.name: self._values[n]
        if v.name == "altitude":
            return lambda: -float(self._sim.x[STATE["position_ned"][0] + 2])
        if v.name == "state_of_charge":
            return lambda: float(self._sim.soc)
        i = _OFFSETS[v.array][v.field][0] + v.index
        array = v.array
        return lambda: float(getattr(self._sim, array)[i])

    def _set(self, name: str, value: Any) -> None:
        self._values[name] = value

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """modelDescription with the unit definitions and initial unknowns pythonfmu leaves out."""
        return complete_model_description(super().to_xml(model_options or {}), self.vars.values())

    # --- simulation
    def _build(self) -> None:
        doc = {**self._doc}
        doc["scenario"] = {**doc["scenario"], "seed": int(self._values["seed"])}
        doc["powertrain"] = {**doc.get("powertrain", {}), "initial_soc": float(self._values["initial_soc"])}
        scenario = scenario_from_dict(doc, source_path=self._doc_path)
        self._sim = Simulation(scenario)
        self._sim.set_armed(True)
        self._payload = 0.0

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._start_us = round(start_time * 1e6)

    def exit_initialization_mode(self) -> None:
        self._build()

    def do_step(self, current_time: float, step_size: float) -> bool:
        sim = self._sim
        dt_us = sim.physics_dt_us
        step_us = step_size * 1e6
        n_us = round(step_us)
        if abs(step_us - n_us) > _TIME_TOLERANCE_US or n_us <= 0 or n_us % dt_us:
            self._refuse(
                f"communication step {step_size!r} s is not a positive multiple of the physics step "
                f"{dt_us * 1e-6:g} s ({1_000_000 // dt_us} Hz)"
            )
        now_us = current_time * 1e6 - self._start_us
        if abs(now_us - sim.time_us) > _TIME_TOLERANCE_US:
            self._refuse(
                f"communication point {current_time!r} s is not where the FMU is "
                f"({(sim.time_us + self._start_us) * 1e-6!r} s): it cannot go back or skip"
            )
        problem = self._apply_inputs()
        if problem:
            self._refuse(problem)
        sim.step(n_us // dt_us)
        return True

    def _refuse(self, reason: str) -> None:
        """Log ``reason`` as an error and fail the call (pythonfmu reports a raised exception as
        fmi2Fatal; a False return would be fmi2Discard, which tools such as FMPy end on silently)."""
        self.log(reason, Fmi2Status.error)
        raise ValueError(reason)

    def _apply_inputs(self) -> str | None:
        """Inputs onto the kernel arrays; a one-line reason when one is not acceptable."""
        values = self._values
        sim = self._sim
        for name in _INPUT_NAMES:
            if not math.isfinite(values[name]):
                return f"input {name} = {values[name]!r} is not a finite number"
        mass = float(values["payload_mass"])
        if mass < 0.0:
            return f"input payload_mass = {mass!r} kg is negative (allowed >= 0 kg)"
        sim.set_actuators([values[f"throttle_{k}"] for k in range(4)], True)
        w0 = PARAM["wind_ned"][0]
        sim.p[w0 : w0 + 3] = (values["wind_north"], values["wind_east"], values["wind_down"])
        if mass != self._payload:
            set_mass_properties(sim.p, sim.airframe, mass, np.zeros(3))
            self._payload = mass
        return None

    def terminate(self) -> None:
        pass
