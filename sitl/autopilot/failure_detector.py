"""Motor failure detection from the ESC reports, as PX4 v1.16's commander does it.

src/modules/commander/failure_detector/FailureDetector.cpp ``updateMotorStatus``: while armed, an
ESC that has reported current once is failed when its throttle is above FD_ACT_MOT_THR and its
current below throttle x FD_ACT_MOT_C2T [A per unit throttle] for FD_ACT_MOT_TOUT [ms]
(FD_ACT_EN 1). The commander then acts with COM_ACT_FAIL_ACT (commander_params.c: 0 warning only,
the default; 1 hold; 2 land; 3 return; 4 terminate), in the air only. Disarming clears it.
The ESC reports come from the vehicle's ESC telemetry (``Autopilot.esc_report``: input current per
motor [A], PX4 order) and the throttle is the autopilot's own motor command.
"""

from __future__ import annotations

from collections.abc import Sequence

from sitl.autopilot.modes import HOLD, LAND, RTL, Mode
from sitl.autopilot.state import FlightState
from sitl.autopilot.types import MAV_SEVERITY_CRITICAL, MAV_SEVERITY_EMERGENCY

ACT_WARN, ACT_HOLD, ACT_LAND, ACT_RETURN, ACT_TERMINATE = 0, 1, 2, 3, 4
_ACTION_MODE: dict[int, Mode] = {ACT_HOLD: HOLD, ACT_LAND: LAND, ACT_RETURN: RTL}


class FailureDetector:
    """Per-motor under-current timers and the motor-failure flag."""

    def __init__(self, state: FlightState) -> None:
        self.state = state
        self._has_current: list[bool] = []
        self._since_us: list[int | None] = []
        self.failed_mask = 0  # bit i: motor i detected as failed
        self.acted = False

    def reset(self) -> None:
        """Disarmed: timers and the failure flag cleared (PX4 clears them when disarmed)."""
        self._since_us = [None] * len(self._since_us)
        self.failed_mask = 0
        self.acted = False

    def update(self, currents_a: Sequence[float], throttles: Sequence[float]) -> list[int]:
        """One ESC report; returns the motors (0-based) newly detected as failed."""
        s, p = self.state, self.state.params
        n = min(len(currents_a), len(throttles))
        if len(self._since_us) != n:
            self._has_current, self._since_us = [False] * n, [None] * n
        if not s.armed or not p["FD_ACT_EN"]:
            self.reset()
            return []
        new = []
        for i in range(n):
            cur, thr = float(currents_a[i]), float(throttles[i])
            if cur > 0.0:
                self._has_current[i] = True
            if not self._has_current[i]:
                continue
            if thr > p["FD_ACT_MOT_THR"] and cur < thr * p["FD_ACT_MOT_C2T"]:
                if self._since_us[i] is None:
                    self._since_us[i] = s.time_us
            else:
                self._since_us[i] = None
            since = self._since_us[i]
            if (
                since is not None
                and s.time_us - since > p["FD_ACT_MOT_TOUT"] * 1000
                and not self.failed_mask & (1 << i)
            ):
                self.failed_mask |= 1 << i
                new.append(i)
        return new

    def reaction(self, motors: list[int], flying: bool) -> tuple[Mode | None, bool]:
        """Events for newly failed ``motors``; (mode to switch to, terminate) per COM_ACT_FAIL_ACT."""
        s = self.state
        names = ", ".join(str(m + 1) for m in motors)
        s.event(MAV_SEVERITY_CRITICAL, f"Motor failure detected: motor {names} (ESC under-current)")
        act = int(s.params["COM_ACT_FAIL_ACT"])
        if not flying or self.acted or act == ACT_WARN:
            return None, False
        self.acted = True
        if act == ACT_TERMINATE:
            s.event(MAV_SEVERITY_EMERGENCY, "Failsafe: motor failure, flight termination")
            return None, True
        mode = _ACTION_MODE.get(act)
        if mode is not None:
            s.event(MAV_SEVERITY_CRITICAL, f"Failsafe: motor failure, {('hold', 'land', 'return')[act - 1]}")
        return mode, False
