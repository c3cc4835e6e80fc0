"""FMI 2.0 co-simulation: the vehicle exported as an FMU, and FMUs of others run inside the simulator.

``export``: ``sitl fmu export`` writes the vehicle and its powertrain as an FMU (pythonfmu) whose
slave (``fmu_model``) steps the same compiled kernel as ``sitl run``; ``variables`` is its
interface, named and united from the kernel's layout tables. ``import_battery`` runs a battery FMU
(FMPy) in place of the built-in pack, ``import_controller`` a controller FMU in place of the
embedded autopilot; ``fmu_check`` checks an FMU's variables against what the scenario maps and
``load_check`` runs that at scenario load.
"""

from bridges.fmi.import_battery import open_battery_fmu
from bridges.fmi.load_check import scenario_fmu_problems
from sitl.scenario import LOAD_CHECKS
from sitl.simulation import EXTERNAL_BATTERY_OPENERS

# the core of sitl imports no bridge: it offers these hooks, and importing this package fills them
if scenario_fmu_problems not in LOAD_CHECKS:
    LOAD_CHECKS.append(scenario_fmu_problems)
EXTERNAL_BATTERY_OPENERS["fmu"] = open_battery_fmu
