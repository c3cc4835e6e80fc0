"""Energy bookkeeping closes: battery energy out = loads + losses + stored (Simulation.energies()).

The balances, each per component (SYSTEM.md §4.2, "energy bookkeeping per motor, per load"):

    battery:    chemical  = terminal + internal loss (R0, R1, R2) + energy stored in the RC branches
    bus:        terminal  = sum of ESC inputs + converter input
    ESC k:      input     = motor input + ESC loss
    motor k:    input     = copper (R i^2) + shaft (k_e w i) + change of the winding's L i^2 / 2
    rotor k:    shaft     = friction + aerodynamic work (Q w) + change of J w^2 / 2
    converter:  input     = loads + converter loss (+ change of L i_L^2/2 + C v_C^2/2 if switched)

Each must close to < 0.5 % of the left-hand side; the measured residuals are far smaller and are
asserted at 1e-5 as well, so that a real leak in the bookkeeping cannot hide under the loose bound.
"""

from __future__ import annotations

import numpy as np
import pytest

from sitl.runner import OpenLoopInput
from sitl.scenario import load_scenario, scenario_from_dict
from sitl.simulation import Simulation


def _residuals(e0: dict, e: dict) -> dict[str, tuple[float, float]]:
    """(left-hand side, right-hand side) of every balance, from the energies at start and end."""
    d = {k: e[k] - e0[k] for k in e}
    return {
        "battery": (
            d["battery_chemical_j"],
            d["battery_terminal_j"] + d["battery_loss_j"] + d["battery_rc_stored_j"],
        ),
        "bus": (d["battery_terminal_j"], float(np.sum(d["esc_input_j"])) + d["converter_input_j"]),
        **{f"esc{k}": (d["esc_input_j"][k], d["motor_input_j"][k] + d["esc_loss_j"][k]) for k in range(4)},
        **{
            f"motor{k}": (
                d["motor_input_j"][k],
                d["motor_copper_j"][k] + d["motor_shaft_j"][k] + d["motor_inductor_j"][k],
            )
            for k in range(4)
        },
        **{
            f"rotor{k}": (
                d["motor_shaft_j"][k],
                d["motor_friction_j"][k] + d["rotor_aero_j"][k] + d["rotor_kinetic_j"][k],
            )
            for k in range(4)
        },
        "converter": (d["converter_input_j"], d["loads_j"] + d["converter_loss_j"] + d["converter_stored_j"]),
    }


def _check(
    res: dict[str, tuple[float, float]], converter: bool, tight: float = 1e-5, loose: tuple[str, ...] = ()
) -> dict[str, float]:
    """Every balance < 0.5 %; those not named in ``loose`` also below ``tight``."""
    rel = {}
    for name, (lhs, rhs) in res.items():
        if name == "converter" and not converter:
            assert lhs == 0.0 and rhs == 0.0
            continue
        assert lhs > 0.0, f"{name}: nothing flowed"
        rel[name] = abs(lhs - rhs) / abs(lhs)
        assert rel[name] < 5e-3, f"{name}: {lhs} J vs {rhs} J"
        if not (loose and name.startswith(loose)):
            assert rel[name] < tight, f"{name}: residual {rel[name]:.2e}"
    return rel


@pytest.mark.parametrize("fidelity", [4, 3])
def test_energy_balance_60_s_hover(fidelity):
    """60 s hover of the iris on its Thevenin pack, DC motors, averaged converter (fidelity 4) or
    no converter (fidelity 3), flown by the open-loop hover trim at 100 Hz as ``sitl run`` does.
    Measured residuals: battery 7e-8 (the RC branches' forward-Euler energy, O(dt)), every other
    balance <= 1e-11."""
    sim = Simulation(load_scenario("hover", {"scenario.fidelity": fidelity, "duration": 60.0}))
    trim = OpenLoopInput(sim)
    trim.prime()
    e0 = sim.energies()
    while sim.time_us < 60_000_000:
        trim(sim.time_us)
        sim.step(10)
    e = sim.energies()
    assert e["battery_terminal_j"] > 9000.0  # ~160 W for 60 s
    _check(_residuals(e0, e), converter=fidelity == 4)


def _schedule_scenario(converter: str, duration_s: float) -> Simulation:
    """From the ground: spin up to 70 %, climb, throttle down to 40 %, cut, spin up again — large
    changes of rotor kinetic and winding energy, so their terms in the balances matter."""
    doc = load_scenario("hover").to_dict()
    doc["scenario"]["duration_s"] = duration_s
    doc["powertrain"] = {"converter": converter}
    doc["initial"] = {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True}
    doc["input"] = {
        "mode": "schedule",
        "armed": True,
        "schedule": [
            {"t_s": 0.0, "throttle": [0.7, 0.7, 0.7, 0.7]},
            {"t_s": 0.4 * duration_s, "throttle": [0.4, 0.45, 0.4, 0.45]},
            {"t_s": 0.6 * duration_s, "throttle": [0.0, 0.0, 0.0, 0.0]},
            {"t_s": 0.8 * duration_s, "throttle": [0.6, 0.6, 0.6, 0.6]},
        ],
    }
    return Simulation(scenario_from_dict(doc, label="energy_schedule"))


@pytest.mark.parametrize("converter, duration_s", [("averaged", 10.0), ("switched", 2.0)])
def test_energy_balance_with_transients(converter, duration_s):
    """The same balances through spin-ups, a throttle cut (windings freewheel to zero current,
    rotors coast down) and a climb; with the switched converter the L/C stored energy enters the
    converter balance. The final throttle leaves the rotors and windings charged, so the stored
    terms are non-zero at the end.

    The rotor balance is not exact here: the electrical half-step converts k_e w0 i at the rotor
    speed of the step start (the back-EMF held over the exact RL step), while RK4 does the
    mechanical work k_e i w(t) with the speed moving during the step. The difference,
    ~ tau_m dw / 2 per step, sums over a spin-up to ~ tau_m Delta_w dt / 2 (0.67 N m stall torque
    x 600 rad/s x 1 ms / 2 = 0.2 J per spin-up): measured 4.3e-4 (10 s) and 1.6e-3 (2 s), first
    order in dt, and
    well within the 0.5 % of the issue. Every other balance stays below 1e-5.
    """
    sim = _schedule_scenario(converter, duration_s)
    trim = OpenLoopInput(sim)
    e0 = sim.energies()
    while sim.time_us < round(duration_s * 1e6):
        trim(sim.time_us)
        sim.step(10)
    e = sim.energies()
    assert np.all(e["rotor_kinetic_j"] > 1.0)
    assert -sim.x[2] > 0.5  # it took off
    _check(_residuals(e0, e), converter=True, loose=("rotor",))
