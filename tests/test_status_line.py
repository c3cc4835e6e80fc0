"""The live status line of a served vehicle (``sitl.run_loop.status_line``)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from sitl.run_loop import status_line
from sitl.scenario import load_scenario
from sitl.simulation import Simulation
from vehicle.layout import X_POS


@pytest.mark.parametrize(
    ("z_m", "shown"), [(0.0, "0.0"), (0.01, "0.0"), (-0.04, "0.0"), (-5.06, "5.1"), (2.0, "-2.0")]
)
def test_altitude_on_the_ground_reads_0_not_minus_0(z_m, shown):
    """A vehicle standing at NED z = +0.0 (or a centimetre below it) read ``alt -0.0 m``."""
    sim = Simulation(load_scenario("hover", {"duration": 1.0}))
    sim.x[X_POS + 2] = z_m  # NED down [m]
    line = status_line(SimpleNamespace(sim=sim, autopilot=None))
    assert line.split("alt", 1)[1].split() == [shown, "m"]
