"""A load-aware fuel gauge: the charge left before the pack's protection cuts off at the present load.

A coulomb count alone (``100 (1 - consumed / capacity)``) says a loaded pack still has ~10 % when its
terminal voltage reaches the cut-off: under load the pack sags by ``I R`` and the protection opens
(``cell_min_voltage``) well before the open-circuit voltage gets there. An autopilot's percentage
failsafes (PX4: ``BAT_LOW_THR`` 15 %, ``BAT_CRIT_THR`` 7 %, ``BAT_EMERGEN_THR`` 5 %) then fire too late.
This gauge reports what a smart-battery fuel gauge (impedance tracking) reports: the charge left
until the loaded voltage reaches the cut-off, as a share of the charge a full pack has before it:

    s_cut(I) = the SoC where  EMF(s) - I R_dc = n_s v_cell,min
    remaining = (s - s_cut(I)) / (1 - s_cut(I))

with ``s`` the coulomb-counted SoC (initial SoC minus the measured charge over the capacity), ``I``
the measured current low-pass filtered over ``CURRENT_FILTER_TAU_S`` (a current step does not make
the gauge jump) times ``LOAD_MARGIN`` (the return and landing draw more than the hover the filter
saw: a climb, the turn home, and a constant-power load's current rising as the pack sags),
``R_dc`` the pack's steady-state resistance (R0 + R1 + R2 of the Thevenin model, the series
resistance of the others) and ``EMF`` the pack model's own open-circuit voltage.
The current rises as the pack sags (constant power), so the gauge falls a little faster than the
coulomb count near the end: at the cut-off it reads ~0 %.
"""

from __future__ import annotations

import math

import numpy as np

from vehicle.layout import (
    P_BAT_CAP,
    P_BAT_MODEL,
    P_BAT_NS,
    P_BAT_R0,
    P_BAT_R1,
    P_BAT_R2,
    P_BAT_SOC0,
    P_BAT_VMIN,
)
from vehicle.model import pack_emf

CURRENT_FILTER_TAU_S = 5.0  # [s] low-pass of the measured current (a hover-to-climb step settles)
# [-] the cut-off is reckoned at this multiple of the filtered current. A full-pack hover with real
# PX4 v1.16 (COM_LOW_BAT_ACT 3) and no margin returned at 7 %, landed at 5 % and touched down with
# the bus at 9.08 V for a 9.0 V cut-off (21 A in the return): too thin; 1.25 leaves ~6 % of the pack.
LOAD_MARGIN = 1.25
SOC_GRID = 401  # points of the EMF(s) table the cut-off SoC is found on (0.25 % steps)
BATTERY_THEVENIN = 2


class FuelGauge:
    """Remaining charge [%] before the cut-off, from the battery monitor's readings."""

    def __init__(self, p: np.ndarray, ocv_soc: np.ndarray, ocv_v: np.ndarray) -> None:
        self.capacity_c = float(p[P_BAT_CAP])  # [C]
        self.initial_soc = float(p[P_BAT_SOC0])  # [-]
        self.cutoff_v = float(p[P_BAT_NS] * p[P_BAT_VMIN])  # [V] pack
        r = float(p[P_BAT_R0])
        if int(p[P_BAT_MODEL]) == BATTERY_THEVENIN:
            r += float(p[P_BAT_R1] + p[P_BAT_R2])
        self.resistance_ohm = r  # [ohm] pack, steady state
        self._soc = np.linspace(0.0, 1.0, SOC_GRID)
        self._emf = np.array([pack_emf(p, ocv_soc, ocv_v, float(s)) for s in self._soc])
        self._current_a = math.nan  # [A] filtered
        self._last_us = -1
        self._cutoff_soc = 0.0  # [-] at the last update

    def cutoff_soc(self, current_a: float) -> float:
        """[-] the SoC at which the loaded pack (``current_a`` [A]) reaches the cut-off voltage."""
        need = self.cutoff_v + max(current_a, 0.0) * self.resistance_ohm
        above = np.nonzero(self._emf >= need)[0]
        if above.size == 0:
            return 1.0
        k = int(above[0])
        if k == 0:
            return 0.0
        e0, e1 = self._emf[k - 1], self._emf[k]
        w = (need - e0) / (e1 - e0) if e1 > e0 else 1.0
        return float(self._soc[k - 1] + w * (self._soc[k] - self._soc[k - 1]))

    def update(self, time_us: int, consumed_c: float, current_a: float) -> float:
        """Remaining [%] (0..100) at ``time_us`` [µs] from the consumed charge [C] and current [A].

        Non-finite readings give NaN (unknown), as the coulomb count does.
        """
        if not (math.isfinite(consumed_c) and math.isfinite(current_a)) or self.capacity_c <= 0.0:
            return math.nan
        if math.isnan(self._current_a) or self._last_us < 0:
            self._current_a = current_a
        else:
            dt = max(time_us - self._last_us, 0) * 1e-6
            a = dt / (CURRENT_FILTER_TAU_S + dt)
            self._current_a += a * (current_a - self._current_a)
        self._last_us = time_us
        soc = self.initial_soc - consumed_c / self.capacity_c
        s_cut = self._cutoff_soc = self.cutoff_soc(LOAD_MARGIN * self._current_a)
        if s_cut >= 1.0:
            return 0.0
        return min(100.0, max(0.0, 100.0 * (soc - s_cut) / (1.0 - s_cut)))

    def time_remaining_s(self, remaining_pct: float) -> float:
        """[s] at the filtered current until the cut-off (NaN when idle or unknown)."""
        i = self._current_a
        if not (math.isfinite(remaining_pct) and math.isfinite(i)) or i < 0.5:
            return math.nan
        usable_c = remaining_pct / 100.0 * (1.0 - self._cutoff_soc) * self.capacity_c
        return usable_c / i
