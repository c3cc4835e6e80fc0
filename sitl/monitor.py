"""The one flight monitor: takeoff, touchdown, the state of charge at touchdown, and when a flight is over.

Every command that flies the embedded autopilot uses it (``sitl run`` served and headless,
``sitl fly``, ``sitl endurance``, the pytest plugin through ``sitl run``), so they agree on what a
flight is: it takes off when the vehicle is armed and off the ground (the autopilot's land
detector), touches down when the land detector says landed again (the *last* touchdown counts:
a vehicle that takes off again has not landed), and is over once it has flown and is disarmed.
"""

from __future__ import annotations

from typing import Any

MONITOR_RATE_HZ = 50


class FlightMonitor:
    """A scheduler task at :data:`MONITOR_RATE_HZ` watching the autopilot flying ``sim``."""

    def __init__(self, autopilot: Any, sim: Any) -> None:
        self.autopilot = autopilot
        self.sim = sim
        self.takeoff_us: int | None = None
        self.touchdown_us: int | None = None
        self.landing_soc: float | None = None  # the pack's state of charge at touchdown [0..1]
        self.landing_remaining_pct: float | None = None  # the autopilot's estimate then [%]
        self._over = False

    def __call__(self, time_us: int) -> None:
        ap = self.autopilot
        if ap.armed and not ap.landed:
            if self.takeoff_us is None:
                self.takeoff_us = time_us
            self.touchdown_us = None  # in the air (again): the last landing counts
            self.landing_soc = self.landing_remaining_pct = None
        elif self.takeoff_us is not None:
            if self.touchdown_us is None and ap.landed:
                self.touchdown_us = time_us
                self.landing_soc = float(self.sim.soc)
                self.landing_remaining_pct = float(ap.status.battery_remaining_pct)
            if not ap.armed:
                self._over = True

    def quiet(self) -> tuple | None:
        """``sitl.scheduler`` quiet task: () while its next firing would change nothing (in the air
        after the takeoff it has seen, or on the ground before one / after it is over), else None."""
        ap = self.autopilot
        if ap.armed and not ap.landed:
            fresh = self.touchdown_us is None and self.landing_soc is None
            fresh = fresh and self.landing_remaining_pct is None
            return () if self.takeoff_us is not None and fresh else None
        if self.takeoff_us is None:
            return ()
        if self.touchdown_us is None and ap.landed:
            return None
        return () if ap.armed or self._over else None

    @property
    def flew(self) -> bool:
        return self.takeoff_us is not None

    def is_over(self) -> bool:
        """True once the vehicle has flown and is disarmed (landed, or cut off in the air)."""
        return self._over

    def figures(self, end_us: int) -> dict[str, Any]:
        """``flight_time_s`` [s] (takeoff to touchdown, or to ``end_us``), ``landing_soc`` when it
        landed (None otherwise: "not measured", never the idle end's state of charge), ``flight_end``
        in words, and ``takeoff_time_s`` / ``touchdown_time_s`` [s] when they happened."""
        if self.takeoff_us is None:
            return {"flight_time_s": 0.0, "landing_soc": None, "flight_end": "never took off"}
        end = self.touchdown_us if self.touchdown_us is not None else end_us
        out: dict[str, Any] = {"flight_time_s": (end - self.takeoff_us) * 1e-6,
                               "takeoff_time_s": self.takeoff_us * 1e-6}  # fmt: skip
        if self.touchdown_us is not None:
            out["touchdown_time_s"] = self.touchdown_us * 1e-6
            out["landing_soc"] = self.landing_soc
            out["flight_end"] = "landed"
        else:
            out["landing_soc"] = None
            out["flight_end"] = f"still flying at t = {end_us * 1e-6:.1f} s"
        return out
