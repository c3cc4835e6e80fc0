"""The batch path (sitl/sweep/batch.py, vehicle.kernel.step_batch) steps each vehicle as Simulation.step does.

Three different vehicles (iris hovering, iris with a payload and wind, the paper's '+' quad at
fidelity 3) are flown open-loop side by side in one batch and one by one; every state, output and
parameter must be identical, bit for bit. OCV tables of other lengths are padded: the padded table
must interpolate exactly as the original.
"""

from __future__ import annotations

import numpy as np
import pytest

from powertrain.battery import interpolate_ocv
from sitl.scenario import load_scenario
from sitl.simulation import Simulation
from sitl.sweep.batch import VehicleBatch, _pad_table

CASES = [
    ("hover", {}),
    ("hover", {"payload.mass_kg": 0.4, "wind.velocity_ned_m_s": [3.0, -1.0, 0.0]}),
    ("paper_hover", {}),
]


def _sims() -> list[Simulation]:
    sims = []
    for name, overrides in CASES:
        sim = Simulation(load_scenario(name, overrides))
        sim.set_payload(True)
        hp = sim.hover()
        sim.set_actuators([hp.throttle * f for f in (1.0, 1.01, 0.99, 1.0)], True)  # a slight yaw/tilt
        sims.append(sim)
    return sims


def test_batch_equals_one_by_one():
    alone = _sims()
    for sim in alone:
        for _ in range(3):
            sim.step(200)
    batch = VehicleBatch(_sims())
    for _ in range(3):
        batch.step(200)
    together = batch.gather()
    for a, b in zip(alone, together, strict=True):
        assert a.time_us == b.time_us == 600_000
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.aux, b.aux)
        assert a.summary() == b.summary()
    # they really flew (and differently): the comparison is not of three resting vehicles
    alts = [s.summary()["max_altitude_m"] for s in together]
    assert len(set(alts)) == 3 and min(alts) > 5.0


def test_batch_refuses_mixed_rates():
    a = Simulation(load_scenario("hover"))
    b = Simulation(load_scenario("hover", {"scenario.physics_rate_hz": 500}))
    with pytest.raises(ValueError, match="one physics rate"):
        VehicleBatch([a, b])


def test_padded_ocv_table_interpolates_as_the_original():
    sim = Simulation(load_scenario("hover"))
    soc, volts = sim.ocv_soc, sim.ocv_v
    ps, pv = _pad_table(soc, volts, soc.size + 5)
    assert ps.size == soc.size + 5 and np.all(np.diff(ps) > 0)
    for s in [*np.linspace(-0.1, 1.1, 241), *soc, 1.0, 0.0]:
        assert interpolate_ocv(float(s), ps, pv) == interpolate_ocv(float(s), soc, volts), s
