"""Buck DC/DC converter: averaged V_out = D V_in and the switched model's ripple (powertrain/dcdc.py
through vehicle/kernel.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.scenario import load_scenario
from sitl.simulation import Simulation
from vehicle.airframe import load_airframe
from vehicle.kernel import step_many
from vehicle.layout import (
    A_IBAT,
    A_IESC,
    A_VBUS,
    A_VBUS_MAX,
    A_VBUS_MIN,
    A_VRAIL,
    P_BAT_R0,
    P_CONV_DUTY,
    P_CONV_ETA,
    P_CONV_FSW,
    P_CONV_L,
    P_CONV_NSUB,
    P_CONV_RL,
    P_CONV_VSET,
    P_LOAD_P,
    P_LOAD_R,
    X_IL,
    X_VC,
)
from vehicle.model import ModelChoice, build_parameters, initial_aux, initial_state

DT_US = 1000


def _hover(scenario: str, fidelity: int) -> Simulation:
    from sitl.runner import OpenLoopInput

    sim = Simulation(load_scenario(scenario, {"scenario.fidelity": fidelity}))
    ol = OpenLoopInput(sim)
    ol.prime()
    for _ in range(50):
        ol(sim.time_us)
        sim.step(10)
    return sim


def test_averaged_fixed_duty_paper():
    """The paper's converter runs at a fixed duty D = 0.4: V_rail = 0.4 V_bus at any bus voltage
    (12.6 V full down to the loaded sag), and its resistor R = 1000 ohm draws
    I_in = D^2 V_bus / (R eta) from the bus: the battery current minus the ESC currents."""
    sim = _hover("paper_hover", 4)
    assert sim.p[P_CONV_DUTY] == 0.4
    for _ in range(5):
        sim.step(100)
        v_bus = sim.aux[A_VBUS]
        assert sim.aux[A_VRAIL] == pytest.approx(0.4 * v_bus, rel=1e-12)
        i_conv = sim.aux[A_IBAT] - sim.aux[A_IESC : A_IESC + 4].sum()
        assert i_conv == pytest.approx(0.16 * v_bus / (1000.0 * sim.p[P_CONV_ETA]), rel=1e-6)


def test_averaged_regulated_duty_iris():
    """The iris converter regulates: D = V_set / V_in, so V_rail = 5 V while the bus is above 5 V,
    and the constant-power loads (2.5 + 3.4 + 1.0 W) draw P / (eta V_bus) from the bus."""
    sim = _hover("hover", 4)
    assert sim.p[P_CONV_DUTY] == 0.0
    for _ in range(5):
        sim.step(100)
        assert sim.aux[A_VBUS] > 5.0
        assert sim.aux[A_VRAIL] == pytest.approx(sim.p[P_CONV_VSET], rel=1e-12)
        i_conv = sim.aux[A_IBAT] - sim.aux[A_IESC : A_IESC + 4].sum()
        # A_IESC divides by the bus voltage of the ESC pass, A_IBAT uses the final one (~3e-6 apart)
        assert i_conv == pytest.approx(6.9 / (0.9 * sim.aux[A_VBUS]), rel=1e-4)


def _switched(battery: str, duty: float, r_load: float = 2.5):
    """Iris switched buck (L = 220 uH, C = 470 uF, 10 kHz, 20 substeps per period) into a resistor
    only (a constant-power load on an open-loop LC buck is a negative resistance and may ring)."""
    af = load_airframe("iris")
    p, rot, s, v = build_parameters(af, ModelChoice("dc", battery, "switched"))
    p[P_CONV_DUTY] = duty
    p[P_LOAD_P] = 0.0
    p[P_LOAD_R] = r_load
    x = initial_state()
    aux = initial_aux(p, s, v, True)
    return x, aux, p, rot, s, v


@pytest.mark.parametrize("duty", [0.3, 0.35, 0.0], ids=["D=0.30", "D=0.35", "regulated"])
def test_switched_inductor_ripple_matches_formula(duty):
    """Continuous conduction, steady state: the inductor current rises for D T with slope
    (V_in - V_out) / L, so its peak-to-peak ripple is dI_L = (V_in - V_out) D / (L f_sw).

    The kernel substeps the converter at dt / n_sub = 1 ms / 200 = 5 us. Stepping the kernel with
    dt = 5 us (one substep per call, the same substep size, the same integer-us clock) exposes
    x[X_IL] at substep resolution. After 0.5 s (the LC transient, f0 = 15.6 Hz, zeta ~ 0.17, has
    died out) ten periods are recorded. On the ideal 11.1 V source the resistor gets
    ~V_out / 2.5 ohm = 1.3-2 A, well above dI/2: continuous conduction (checked: min i_L > 0).
    The formula must hold within 10 %; the averaged relation V_out = D V_in - R_L,dc I_load as well,
    within 1 %. (regulated: D = 5 / 11.1 = 0.4505; the 20-substep PWM realises 9/20 = 0.45.)
    """
    x, aux, p, rot, s, v = _switched("ideal", duty)
    t = step_many(x, aux, p, rot, s, v, 0, DT_US, 500)
    assert int(p[P_CONV_NSUB] * p[P_CONV_FSW] * 5e-6 + 0.5) == 1  # one substep per 5 us call
    n = 10 * round(1.0 / (p[P_CONV_FSW] * 5e-6))
    i_l = np.empty(n)
    v_c = np.empty(n)
    for k in range(n):
        t = step_many(x, aux, p, rot, s, v, t, 5, 1)
        i_l[k] = x[X_IL]
        v_c[k] = x[X_VC]
    v_in = aux[A_VBUS]
    v_out = v_c.mean()
    d = duty if duty > 0.0 else p[P_CONV_VSET] / v_in
    ripple = (v_in - v_out) * d / (p[P_CONV_L] * p[P_CONV_FSW])
    assert i_l.min() > 0.0, "not in continuous conduction"
    assert np.ptp(i_l) == pytest.approx(ripple, rel=0.10)
    assert v_out == pytest.approx(d * v_in - p[P_CONV_RL] * v_out / 2.5, rel=0.01)


def test_switched_converter_puts_ripple_on_the_bus():
    """On the Thevenin pack the switch current s i_L flows through R0: the bus is at E with the
    switch open and at E - R0 i_L with it closed, so within a step max - min = R0 i_L (i_L between
    its min and max over the period). The averaged converter draws a smooth current: no ripple."""
    x, aux, p, rot, s, v = _switched("thevenin", 0.0)
    t = step_many(x, aux, p, rot, s, v, 0, DT_US, 500)
    i_l = np.empty(200)
    for k in range(200):
        t = step_many(x, aux, p, rot, s, v, t, 5, 1)
        i_l[k] = x[X_IL]
    t = step_many(x, aux, p, rot, s, v, t, DT_US, 1)
    swing = aux[A_VBUS_MAX] - aux[A_VBUS_MIN]
    r0 = p[P_BAT_R0]
    assert swing > 0.0
    assert r0 * i_l.min() * 0.99 <= swing <= r0 * i_l.max() * 1.01

    af = load_airframe("iris")
    p, rot, s, v = build_parameters(af, ModelChoice("dc", "thevenin", "averaged"))
    x = initial_state()
    aux = initial_aux(p, s, v, True)
    step_many(x, aux, p, rot, s, v, 0, DT_US, 10)
    assert aux[A_VBUS_MAX] - aux[A_VBUS_MIN] == 0.0


def test_switched_bundled_loads_keep_the_rail_regulated():
    """The bundled iris switched converter with its constant-power avionics loads (6.9 W) on an ideal
    source: an open-loop buck with an LC filter and a constant-power load is stable only if
    |R_neg| = V^2 / P = 3.6 ohm exceeds L / (R_L,dc C) (Middlebrook); with C below 1.2 mF the
    rail would ring (a limit cycle into discontinuous conduction); the airframe's C = 2.2 mF is
    chosen above that limit, and the rail must hold within 5 % of 5 V.
    """
    af = load_airframe("iris")
    p, rot, s, v = build_parameters(af, ModelChoice("dc", "ideal", "switched"))
    x = initial_state()
    aux = initial_aux(p, s, v, True)
    t = step_many(x, aux, p, rot, s, v, 0, DT_US, 1500)
    rail = np.empty(300)
    for k in range(300):
        t = step_many(x, aux, p, rot, s, v, t, DT_US, 1)
        rail[k] = x[X_VC]
    assert np.all(np.abs(rail - 5.0) < 0.25)
