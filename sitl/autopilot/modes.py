"""The (main, sub) PX4 custom modes the embedded autopilot flies, as the tuples its parts compare."""

from __future__ import annotations

from sitl.autopilot.types import (
    MAIN_AUTO,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    SUB_LAND,
    SUB_LOITER,
    SUB_MISSION,
    SUB_ORBIT,
    SUB_READY,
    SUB_RTL,
    SUB_TAKEOFF,
)

Mode = tuple[int, int]

HOLD: Mode = (MAIN_AUTO, SUB_LOITER)
READY: Mode = (MAIN_AUTO, SUB_READY)
TAKEOFF: Mode = (MAIN_AUTO, SUB_TAKEOFF)
MISSION: Mode = (MAIN_AUTO, SUB_MISSION)
RTL: Mode = (MAIN_AUTO, SUB_RTL)
LAND: Mode = (MAIN_AUTO, SUB_LAND)
OFFBOARD: Mode = (MAIN_OFFBOARD, 0)
ORBIT: Mode = (MAIN_POSCTL, SUB_ORBIT)
