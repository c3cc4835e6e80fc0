"""Battery pack models: ideal source, the paper's extended Shepherd pack, Thevenin (OCV + RC).

All three share one interface so that the kernel runs them through one code path:
``open_circuit_voltage`` gives the pack EMF, ``series_resistance`` the ohmic resistance, and the
Thevenin RC branches evolve with ``rc_branch_derivative``. Currents are discharge-positive.
"""

from __future__ import annotations

import numpy as np

from common.jit import njit

BATTERY_IDEAL = 0
BATTERY_SHEPHERD = 1
BATTERY_THEVENIN = 2
# a model outside the kernel (an imported FMU, bridges/fmi/import_battery.py): its EMF, the terminal
# voltage it gave plus R0 times the current it was given, is set as the ideal voltage before each
# coupling interval; the bus solve puts R0 back in series (no kernel branch: the hot loop is unchanged)
BATTERY_EXTERNAL = 3

# Shepherd's K/SoC term diverges at empty; below this SoC the pack is treated as exhausted.
SHEPHERD_MIN_SOC = 1e-3


@njit
def state_of_charge(initial_soc: float, charge_drawn_c: float, capacity_c: float) -> float:
    """SoC [-] from the initial SoC, the charge drawn [C] and the pack capacity [C], kept in [0, 1].

    This is the paper's eqs. 2-3 (dQ/dt = i, SoC = min(Q, Q_bat)/Q_bat) written with the charge
    drawn instead of the charge content.
    """
    soc = initial_soc - charge_drawn_c / capacity_c
    if soc < 0.0:
        return 0.0
    if soc > 1.0:
        return 1.0
    return soc


@njit
def interpolate_ocv(soc: float, table_soc: np.ndarray, table_cell_v: np.ndarray) -> float:
    """Cell open-circuit voltage [V] at ``soc`` [-] by linear interpolation of a table."""
    n = table_soc.shape[0]
    if soc <= table_soc[0]:
        return table_cell_v[0]
    if soc >= table_soc[n - 1]:
        return table_cell_v[n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:  # bisection: tables are short but this keeps it O(log n)
        mid = (lo + hi) // 2
        if table_soc[mid] <= soc:
            lo = mid
        else:
            hi = mid
    w = (soc - table_soc[lo]) / (table_soc[hi] - table_soc[lo])
    return table_cell_v[lo] + w * (table_cell_v[hi] - table_cell_v[lo])


@njit
def open_circuit_voltage(
    model: int,
    soc: float,
    cells_series: float,
    ideal_voltage: float,
    cell_max_voltage: float,
    polarization_v: float,
    table_soc: np.ndarray,
    table_cell_v: np.ndarray,
) -> float:
    """Pack EMF [V].

    ideal, and external (an imported model's EMF, set per coupling): ``ideal_voltage``; Shepherd
    (paper eqs. 1 and 4): ``n_s (v_cell,max - K_bat / SoC)``; Thevenin: ``n_s OCV_cell(SoC)`` from
    the table.
    """
    if model == BATTERY_IDEAL or model == BATTERY_EXTERNAL:
        return ideal_voltage
    if model == BATTERY_SHEPHERD:
        s = soc if soc > SHEPHERD_MIN_SOC else SHEPHERD_MIN_SOC
        v_cell = cell_max_voltage - polarization_v / s
        if v_cell < 0.0:
            v_cell = 0.0
        return cells_series * v_cell
    return cells_series * interpolate_ocv(soc, table_soc, table_cell_v)


@njit
def rc_branch_derivative(current_a: float, branch_voltage_v: float, r_ohm: float, c_f: float) -> float:
    """dv/dt [V/s] of one Thevenin RC branch: ``C dv/dt = i - v / R``."""
    if r_ohm <= 0.0 or c_f <= 0.0:
        return 0.0
    return current_a / c_f - branch_voltage_v / (r_ohm * c_f)
