"""The built-in Shepherd pack (powertrain/battery.py) as a pythonfmu co-simulation slave.

A battery FMU to import with ``[powertrain] battery_fmu`` (examples/fmi/battery_fmu.toml): inputs
current [A] and temperature [K], outputs terminal voltage [V] and state of charge [1], the pack's
numbers as parameters. It calls the kernel's own pack functions, so a flight on it matches the
flight on the built-in pack (tests/test_fmi_battery.py). Build it with
``python examples/fmi/build_pack.py`` (pythonfmu). ``current_unit`` is a build-time switch the
unit-check test uses.
"""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability

from bridges.fmi.slave_support import RealWithUnit, complete_model_description, pin_binary
from powertrain.battery import BATTERY_SHEPHERD, open_circuit_voltage, state_of_charge

_NO_TABLE = np.zeros(1)  # the OCV table of the Thevenin pack: unused by Shepherd


class ShepherdPack(Fmi2Slave):
    """Extended Shepherd pack: v = n_s (v_max - K / SoC) - R i."""

    def __init__(self, current_unit="A", **kwargs):
        super().__init__(**kwargs)
        pin_binary(self.resources, type(self).__name__)  # see bridges/fmi/slave_support.py
        self.current = 0.0
        self.temperature = 298.15
        self.voltage = 0.0
        self.soc = 1.0
        self.cells = 4.0
        self.capacity = 18000.0
        self.cell_max_voltage = 4.2
        self.polarization = 0.01
        self.resistance = 0.02
        self.initial_soc = 1.0
        self.charge = 0.0
        self.register_variable(RealWithUnit("current", current_unit, causality=Fmi2Causality.input))
        self.register_variable(RealWithUnit("temperature", "K", causality=Fmi2Causality.input))
        self.register_variable(RealWithUnit("voltage", "V", causality=Fmi2Causality.output))
        self.register_variable(RealWithUnit("soc", "1", causality=Fmi2Causality.output))
        for name, unit in (
            ("cells", "1"),
            ("capacity", "C"),
            ("cell_max_voltage", "V"),
            ("polarization", "V"),
            ("resistance", "ohm"),
            ("initial_soc", "1"),
        ):
            self.register_variable(
                RealWithUnit(name, unit, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )

    def to_xml(self, model_options=None):
        return complete_model_description(super().to_xml(model_options or {}), self.vars.values())

    def _outputs(self):
        self.soc = state_of_charge(self.initial_soc, self.charge, self.capacity)
        ocv = open_circuit_voltage(
            BATTERY_SHEPHERD,
            self.soc,
            self.cells,
            0.0,
            self.cell_max_voltage,
            self.polarization,
            _NO_TABLE,
            _NO_TABLE,
        )
        self.voltage = ocv - self.resistance * self.current

    def exit_initialization_mode(self):
        self.charge = 0.0
        self._outputs()

    def do_step(self, current_time, step_size):
        self.charge += self.current * step_size
        self._outputs()
        return True
