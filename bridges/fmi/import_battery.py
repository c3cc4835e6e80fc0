"""A battery FMU in place of the built-in pack: ``[powertrain] battery_fmu = "pack.fmu"``.

The seam is the kernel's battery model ``external`` (``powertrain.battery.BATTERY_EXTERNAL``): the
kernel's pack EMF is a parameter (``battery_ideal_voltage``), here ``EMF = V + R * I`` from the
FMU's terminal voltage ``V`` at the current ``I`` it was given, and the bus is solved with ``R``
in series (``powertrain.battery_fmu_resistance_ohm``; 0 = an ideal source at the FMU's voltage).
The compiled step has no branch for it (bench/rtf.py unchanged). Every
coupling interval (``battery_fmu_step_s``, default one physics step) the compiled kernel runs, then
the FMU gets the interval's mean current (charge drawn / interval) and the pack temperature, steps
over the same interval and gives the voltage and SoC the next interval runs on: the classic
explicit co-simulation, one interval behind. With ``R`` the pack's own ohmic resistance the lag
drops out for the ohmic part, so an FMU of the built-in Shepherd pack flies like the built-in pack.

The airframe's battery still gives the cell count, capacity and cut-off voltage (battery monitor,
autopilot, pack protection: it cuts off on the terminal voltage, or when the kernel's coulomb count
of the same current against the airframe's capacity is empty). The SoC the simulation reports is
the FMU's. The built-in path is untouched: ``Simulation.step`` calls this only when a battery FMU
is configured.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bridges.fmi.fmu_check import (
    CoSimulation,
    Port,
    check_ports,
    check_start_values,
    read_description,
    unit_of,
)
from sitl.scenario import ScenarioError
from vehicle.kernel import step_many
from vehicle.layout import BATTERY_MODELS, P_BAT_MODEL, P_BAT_R0, P_BAT_R1, P_BAT_R2, P_BAT_VIDEAL, X_CHARGE
from vehicle.sensors import BATTERY_TEMPERATURE_C

KELVIN_OFFSET = 273.15
TEMPERATURE_UNITS = {"K": KELVIN_OFFSET, "degC": 0.0}  # the pack temperature [degC] + offset


@dataclass(frozen=True)
class BatteryFmuConfig:
    """What the scenario says about the battery FMU (``[powertrain]`` ``battery_fmu*`` fields)."""

    path: Path
    current: str = "current"  # FMU input [A], discharge positive
    temperature: str | None = "temperature"  # FMU input [K or degC]; None: the FMU has none
    voltage: str = "voltage"  # FMU output [V], terminal voltage
    soc: str = "soc"  # FMU output [1], 0..1
    resistance_ohm: float = 0.0  # series resistance the bus solve puts behind the voltage
    step_s: float | None = None  # coupling interval [s]; None = the physics step
    start: dict[str, float] = field(default_factory=dict)  # FMU parameter start values


def battery_ports(cfg: BatteryFmuConfig) -> list[Port]:
    """The variables the scenario maps, with their expected causality and units."""
    f = "powertrain.battery_fmu"
    ports = [
        Port(f"{f}_current", cfg.current, "input", ("A",)),
        Port(f"{f}_voltage", cfg.voltage, "output", ("V",)),
        Port(f"{f}_soc", cfg.soc, "output", ("1", "")),
    ]
    if cfg.temperature is not None:
        ports.append(Port(f"{f}_temperature", cfg.temperature, "input", tuple(TEMPERATURE_UNITS)))
    return ports


def check_battery_fmu(cfg: BatteryFmuConfig) -> Any:
    """The FMU's model description, or a ScenarioError listing every mapping problem."""
    md = read_description(cfg.path, "powertrain.battery_fmu")
    label = cfg.path.name
    errors = check_ports(md, battery_ports(cfg), label)
    errors += check_start_values(md, cfg.start, "powertrain.battery_fmu_start", label)
    if errors:
        raise ScenarioError([f"{label}: {e}" for e in errors])
    return md


class BatteryFmu:
    """A running battery FMU coupled to a simulation's kernel arrays."""

    def __init__(self, cfg: BatteryFmuConfig, physics_dt_us: int) -> None:
        md = check_battery_fmu(cfg)
        self.cfg = cfg
        interval_us = physics_dt_us if cfg.step_s is None else round(cfg.step_s * 1e6)
        if interval_us <= 0 or interval_us % physics_dt_us:
            raise ScenarioError(
                [
                    f"powertrain.battery_fmu_step_s = {cfg.step_s!r} is not a whole number of physics "
                    f"steps ({physics_dt_us * 1e-6:g} s)"
                ]
            )
        self.steps_per_interval = interval_us // physics_dt_us
        self.interval_s = interval_us * 1e-6
        self.fmu = CoSimulation(cfg.path, md, "battery")
        names_in = [cfg.current] + ([cfg.temperature] if cfg.temperature else [])
        self._in = self.fmu.references(names_in)
        self._out = self.fmu.references([cfg.voltage, cfg.soc])
        self._temperature = (
            BATTERY_TEMPERATURE_C + TEMPERATURE_UNITS[unit_of(md, cfg.temperature)]
            if cfg.temperature
            else None
        )
        start = dict(cfg.start)
        start[cfg.current] = 0.0
        if cfg.temperature:
            start[cfg.temperature] = self._temperature
        self.fmu.initialize(start)
        self._fmu_time_s = 0.0
        self._in_interval = 0  # physics steps done in the current coupling interval
        self._charge_at_coupling = 0.0
        self.couplings = 0
        self.voltage = self.current = 0.0  # [V], [A]: the FMU's last terminal voltage, its current
        self.soc = 1.0  # [-] the FMU's last state of charge

    def attach(self, p: Any) -> None:
        """Switch the kernel parameters ``p`` to the external model with the FMU's initial outputs."""
        p[P_BAT_MODEL] = BATTERY_MODELS["external"]
        p[P_BAT_R0] = self.cfg.resistance_ohm
        p[P_BAT_R1] = 0.0  # the FMU holds any dynamics of its own
        p[P_BAT_R2] = 0.0
        voltage, soc = self.fmu.fmu.getReal(self._out)
        self._set(p, voltage, 0.0, soc)

    def _set(self, p: Any, voltage: float, current: float, soc: float) -> None:
        for name, value in (("voltage", voltage), ("soc", soc)):
            if value != value or value in (float("inf"), float("-inf")):
                raise RuntimeError(
                    f"battery FMU {self.cfg.path.name}: output {name} = {value!r} is not finite"
                )
        self.voltage, self.current, self.soc = float(voltage), float(current), float(soc)
        p[P_BAT_VIDEAL] = self.voltage + self.cfg.resistance_ohm * self.current  # the EMF behind R

    def step(self, sim: Any, n: int) -> None:
        """Advance ``sim`` by ``n`` physics steps, coupling the FMU at every interval boundary."""
        k = self.steps_per_interval
        while n > 0:
            m = min(n, k - self._in_interval)
            sim.time_us = step_many(
                sim.x, sim.aux, sim.p, sim.rot, sim.ocv_soc, sim.ocv_v, sim.time_us, sim.physics_dt_us, m
            )
            n -= m
            self._in_interval += m
            if self._in_interval == k:
                self._couple(sim)

    def _couple(self, sim: Any) -> None:
        charge = float(sim.x[X_CHARGE])
        current = (charge - self._charge_at_coupling) / self.interval_s
        self._charge_at_coupling = charge
        fmu = self.fmu.fmu
        values = [current] if self._temperature is None else [current, self._temperature]
        fmu.setReal(self._in, values)
        fmu.doStep(currentCommunicationPoint=self._fmu_time_s, communicationStepSize=self.interval_s)
        self.couplings += 1
        self._fmu_time_s = self.couplings * self.interval_s  # no float drift over long runs
        voltage, soc = fmu.getReal(self._out)
        self._set(sim.p, voltage, current, soc)
        self._in_interval = 0

    def close(self) -> None:
        self.fmu.close()


def battery_config(scenario: Any) -> BatteryFmuConfig:
    """The battery FMU configuration of a scenario whose ``powertrain.battery_fmu`` is set."""
    pt = scenario.powertrain
    path = Path(pt.battery_fmu).expanduser()
    if not path.is_absolute() and scenario.source_path is not None:
        path = Path(scenario.source_path).parent / path
    return BatteryFmuConfig(
        path=path.resolve(),
        current=pt.battery_fmu_current,
        temperature=pt.battery_fmu_temperature or None,
        voltage=pt.battery_fmu_voltage,
        soc=pt.battery_fmu_soc,
        resistance_ohm=pt.battery_fmu_resistance_ohm,
        step_s=pt.battery_fmu_step_s,
        start=dict(pt.battery_fmu_start),
    )


def open_battery_fmu(scenario: Any) -> BatteryFmu:
    """Load, check and initialize the scenario's battery FMU (ScenarioError on a bad mapping)."""
    try:
        import fmpy  # noqa: F401
    except ImportError:
        raise ScenarioError(
            ["powertrain.battery_fmu: running an FMU needs FMPy (pip install 'quadsitl[fmi]')"]
        ) from None
    return BatteryFmu(battery_config(scenario), scenario.physics_dt_us)
