"""Battery awareness as PX4's ``Battery`` class does it, from BATTERY_STATUS only.

- Voltage-based state of charge: cell voltage ``V / BAT_N_CELLS`` plus the load compensation
  ``BAT_R_INTERNAL * I`` (the sag under the measured current), mapped linearly from
  ``BAT_V_EMPTY`` (0) to ``BAT_V_CHARGED`` (1).
- Coulomb counting: ``current_consumed`` [mAh] against ``BAT1_CAPACITY`` [mAh]. The first reading
  initialises the charge from the voltage estimate; afterwards the charge follows the counter and is
  pulled toward the voltage estimate with PX4's weight ``3e-4 (1 - soc_v)`` per 100 Hz update
  (scaled to the actual update rate), which grows as the pack empties. Without a capacity the
  voltage estimate is used (low-pass filtered).
- Warnings: remaining below ``BAT_LOW_THR`` / ``BAT_CRIT_THR`` / ``BAT_EMERGEN_THR`` -> warning
  level 1 / 2 / 3 (PX4 battery_status.warning); the level only ever rises in one flight.
"""

from __future__ import annotations

import math

from sitl.autopilot.params import ParameterStore
from sitl.messages import UINT16_MAX, BatteryStatus

WARNING_NONE = 0
WARNING_LOW = 1
WARNING_CRITICAL = 2
WARNING_EMERGENCY = 3
WARNING_NAMES = {
    WARNING_NONE: "ok",
    WARNING_LOW: "low",
    WARNING_CRITICAL: "critical",
    WARNING_EMERGENCY: "emergency",
}


def pack_voltage_v(msg: BatteryStatus) -> float:
    """Pack voltage [V] as MAVSDK decodes BATTERY_STATUS (sum of cells until UINT16_MAX, + ext)."""
    mv = 0
    for v in msg.voltages:
        if v == UINT16_MAX:
            break
        mv += v
    for v in msg.voltages_ext:
        if v > 1:
            mv += v
    return mv * 1e-3


class BatteryMonitor:
    """The autopilot's battery estimate, updated with each BATTERY_STATUS."""

    def __init__(self, params: ParameterStore) -> None:
        self.params = params
        self.voltage_v = math.nan
        self.current_a = math.nan
        self.filtered_voltage_v = math.nan
        self.remaining = math.nan  # [-] 0..1
        self.remaining_voltage = math.nan  # [-] voltage-based estimate
        self.consumed_mah = 0.0
        self.warning = WARNING_NONE
        self._last_consumed: float | None = None
        self._last_time_us: int | None = None

    def voltage_based(self, voltage_v: float, current_a: float) -> float:
        p = self.params
        cell = voltage_v / p["BAT_N_CELLS"]
        if math.isfinite(current_a):
            cell += p["BAT_R_INTERNAL"] * current_a
        v_empty, v_full = p["BAT_V_EMPTY"], p["BAT_V_CHARGED"]
        return min(1.0, max(0.0, (cell - v_empty) / max(v_full - v_empty, 1e-3)))

    def update(self, time_us: int, msg: BatteryStatus) -> int:
        """Fold in one BATTERY_STATUS; returns the new warning level."""
        v = pack_voltage_v(msg)
        i = msg.current_battery * 0.01 if msg.current_battery != -1 else math.nan
        self.voltage_v, self.current_a = v, i
        dt = (time_us - self._last_time_us) * 1e-6 if self._last_time_us is not None else 0.0
        self._last_time_us = time_us
        if not math.isfinite(self.filtered_voltage_v):
            self.filtered_voltage_v = v
        else:
            a = min(1.0, dt / 1.0) if dt > 0 else 1.0  # ~1 s low-pass (PX4 filters the voltage too)
            self.filtered_voltage_v += a * (v - self.filtered_voltage_v)
        soc_v = self.voltage_based(self.filtered_voltage_v, i)
        self.remaining_voltage = soc_v
        cap = self.params["BAT1_CAPACITY"]
        consumed = float(msg.current_consumed) if msg.current_consumed >= 0 else math.nan
        if cap > 0 and math.isfinite(consumed):
            if self._last_consumed is None or not math.isfinite(self.remaining):
                self.remaining = soc_v
            else:
                self.remaining -= (consumed - self._last_consumed) / cap
                w = 3e-4 * (1.0 - soc_v) * (dt * 100.0 if dt > 0 else 1.0)
                w = min(max(w, 0.0), 1.0)
                self.remaining = (1.0 - w) * self.remaining + w * soc_v
            self._last_consumed = consumed
            self.consumed_mah = consumed
        else:
            self.remaining = soc_v
        self.remaining = min(1.0, max(0.0, self.remaining))
        p = self.params
        level = WARNING_NONE
        if self.remaining < p["BAT_EMERGEN_THR"]:
            level = WARNING_EMERGENCY
        elif self.remaining < p["BAT_CRIT_THR"]:
            level = WARNING_CRITICAL
        elif self.remaining < p["BAT_LOW_THR"]:
            level = WARNING_LOW
        self.warning = max(self.warning, level)
        return self.warning

    def reset_warning(self) -> None:
        """A new flight (disarmed on the ground): the level may start lower again."""
        self.warning = WARNING_NONE
