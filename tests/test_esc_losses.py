"""ESC losses of the MOSFET bridge (powertrain/esc.py through vehicle/kernel.py) and the ripple
heat the averaged power electronics hide (sitl/study/ripple.py), against hand-written formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from powertrain.esc import MOSFET_DATASHEET_REFERENCE_K
from sitl.scenario import ScenarioError, scenario_from_dict
from sitl.simulation import Simulation
from sitl.study import ripple
from vehicle.airframe import AirframeError, load_airframe
from vehicle.kernel import thermal_step
from vehicle.layout import (
    A_DUTY,
    A_IMOT,
    A_RON_DEV,
    A_VBUS,
    P_ESC_LOSS,
    P_MOTOR_L,
    P_T_AMB,
    X_DT_ESC,
    X_E_COPPER,
    X_E_ESC_LOSS,
    X_E_MOT_IN,
)


def _hover(esc_losses: str) -> Simulation:
    sim = Simulation(
        scenario_from_dict(
            {
                "scenario": {"airframe": "iris", "duration_s": 30.0},
                "initial": {"position_ned_m": [0.0, 0.0, -20.0]},
                "input": {"mode": "hover"},
                "powertrain": {"esc_losses": esc_losses, "thermal": False},
            }
        )
    )
    hp = sim.hover()
    sim.set_actuators([hp.throttle] * 4, True)
    sim.step(3000)  # the RL and rotor transients settle
    return sim


def test_bridge_loss_is_conduction_plus_switching_from_the_datasheet():
    """At a steady hover the ESC's loss power is, written out by hand from the NVTFS4C05N figures:
    P_q + 2 R_on (I^2 + dI^2/12) + f (V I (t_r + t_f) / 2 + C_oss V^2 + 2 Q_g V_gs + V_SD I 2 t_dead),
    dI = V d (1 - d) / (L f). The fixed-efficiency model at the same point loses (1/eta - 1) P_out."""
    sim = _hover("mosfet")
    m = sim.airframe.esc.mosfet
    x0 = sim.x.copy()
    sim.step(1)
    dt = sim.physics_dt_us * 1e-6
    v, d, i = sim.aux[A_VBUS], sim.aux[A_DUTY], sim.aux[A_IMOT]
    f = m.pwm_frequency_hz
    ripple_pp = v * d * (1.0 - d) / (sim.p[P_MOTOR_L] * f)
    conduction = 2.0 * m.r_ds_on_ohm * (i * i + ripple_pp**2 / 12.0)
    switching = f * (
        0.5 * v * i * m.switching_time_s
        + m.output_capacitance_f * v * v
        + 2.0 * m.gate_charge_c * m.gate_voltage_v
        + m.diode_voltage_v * i * 2.0 * m.dead_time_s
    )
    expected = m.quiescent_power_w + conduction + switching
    loss = (sim.x[X_E_ESC_LOSS] - x0[X_E_ESC_LOSS]) / dt
    assert 0.3 < expected < 1.5
    # (the aux bus voltage is the end-of-step solve, the kernel's the one of the ESC pass: ~1e-6 apart)
    assert loss == pytest.approx(expected, rel=1e-5)
    assert conduction > switching > 0.0  # at 24 kHz and 6 A a low-R_on bridge loses mostly in conduction
    # the winding carries the same ripple: its copper heat is R (I^2 + dI^2/12) over the step
    copper = (sim.x[X_E_COPPER] - x0[X_E_COPPER]) / dt
    r_m = sim.airframe.motor.resistance_ohm
    assert copper == pytest.approx(r_m * (i * i + ripple_pp**2 / 12.0), rel=1e-5)

    flat = _hover("efficiency")
    x0 = flat.x.copy()
    flat.step(1)
    p_out = (flat.x[X_E_MOT_IN] - x0[X_E_MOT_IN]) / dt
    loss_flat = (flat.x[X_E_ESC_LOSS] - x0[X_E_ESC_LOSS]) / dt
    assert loss_flat == pytest.approx((1.0 / flat.airframe.esc.efficiency - 1.0) * p_out, rel=1e-9)


def test_mosfet_resistance_follows_the_esc_node_temperature():
    """R_DS(on) at the ESC node's temperature: 1 + 0.4 %/K above the datasheet's 25 degC."""
    sim = Simulation(
        scenario_from_dict(
            {
                "scenario": {"airframe": "iris"},
                "powertrain": {"esc_losses": "mosfet"},
                "environment": {"temperature_c": 0.0},
            }
        )
    )
    sim.x[X_DT_ESC] = 80.0  # 80 degC
    thermal_step(sim.x, sim.aux, sim.p, 0.0)
    t = sim.p[P_T_AMB] + 80.0
    coeff = sim.airframe.esc.mosfet.r_ds_on_temperature_coefficient
    assert sim.aux[A_RON_DEV] == pytest.approx(coeff * (t - MOSFET_DATASHEET_REFERENCE_K), rel=1e-12)
    assert sim.aux[A_RON_DEV] == pytest.approx(0.004 * 55.0, rel=1e-9)
    assert sim.aux[A_RON_DEV + 1] == pytest.approx(0.004 * -25.0, rel=1e-9)  # the others at 0 degC


def test_switched_winding_rms_is_dc_plus_triangle_ripple():
    """The winding stepped exactly through each PWM on/off interval: its mean is the averaged
    current (d V - E) / R and its mean square I_dc^2 + dI^2 / 12 with dI = V d (1 - d) / (L f),
    to 1 % of the ripple term (L / R = 0.33 ms against a 42 us period)."""
    v, d, emf, r, l_h, f = 11.4, 0.55, 5.5, 0.12, 40e-6, 24000.0
    i_mean, i_rms, _t, i_wave = ripple.switched_winding(v, d, emf, r, l_h, f)
    i_dc = (d * v - emf) / r
    d_i = v * d * (1.0 - d) / (l_h * f)
    assert i_mean == pytest.approx(i_dc, rel=1e-9)
    assert i_rms**2 - i_dc**2 == pytest.approx(d_i**2 / 12.0, rel=0.01)
    assert np.ptp(i_wave) == pytest.approx(d_i, rel=0.02)


def test_ripple_study_extra_heat_of_the_iris_converters():
    """`sitl study ripple`: the switched ESC winding and the switched DC/DC inductor (the kernel's
    own switched model) carry I_rms^2 = I_dc^2 + dI^2/12 within 2 % (5 %) of the ripple term, and the extra
    heat over the averaged models is positive and that term times R."""
    cases = {c.name: c for c in ripple.run_study()}
    # the buck's 20-substep PWM realises duty 9/20 against the analytic V_set / V_in = 0.4505, and
    # its output capacitor ripples: 5 % there
    for c, rel in ((cases["esc_winding"], 0.02), (cases["dcdc_inductor"], 0.05)):
        extra_ms = c.rms_switched_a**2 - c.dc_current_a**2
        assert extra_ms == pytest.approx(c.ripple_pp_a**2 / 12.0, rel=rel), c.name
        assert c.extra_heat_w == pytest.approx(c.resistance_ohm * c.ripple_pp_a**2 / 12.0, rel=rel)
    assert 0.01 < cases["esc_winding"].extra_share < 0.05  # a few % more I^2 R in the winding
    assert cases["dcdc_inductor"].extra_share > 0.03
    assert "ripple esc_winding: I_dc" in cases["esc_winding"].line()


def test_mosfet_model_closes_the_energy_balance_and_lasts_longer():
    """Every watt the bridge loses heats the ESC node: the heat balance closes; and a bridge that
    loses ~0.7 W instead of 5 % of ~40 W draws less from the pack at the same hover."""
    sims = {}
    for kind in ("efficiency", "mosfet"):
        sim = Simulation(
            scenario_from_dict(
                {
                    "scenario": {"airframe": "iris"},
                    "initial": {"position_ned_m": [0.0, 0.0, -20.0]},
                    "powertrain": {"esc_losses": kind},
                }
            )
        )
        hp = sim.hover()
        sim.set_actuators([hp.throttle] * 4, True)
        sim.step(5000)
        sims[kind] = (sim, hp)
    sim, hp = sims["mosfet"]
    e = sim.energies()
    heat_in = (
        e["battery_loss_j"] + e["motor_copper_j"].sum() + e["motor_friction_j"].sum() + e["esc_loss_j"].sum()
    ) + e["battery_entropic_j"]  # the cells' reversible heat, which is no electrical loss
    assert e["heat_stored_j"] + e["heat_to_ambient_j"] == pytest.approx(heat_in, rel=1e-9)
    assert sim.p[P_ESC_LOSS] == 1.0
    flat_sim, flat_hp = sims["efficiency"]
    assert hp.electrical_power_w < flat_hp.electrical_power_w - 4.0
    assert sim.energies()["battery_terminal_j"] < flat_sim.energies()["battery_terminal_j"]


def test_mosfet_figures_are_all_or_none_and_required(tmp_path):
    """An airframe giving part of the MOSFET figures is refused naming the missing ones; a scenario
    asking for the MOSFET model of an airframe without them is refused in one line."""
    text = load_airframe("iris").path.read_text(encoding="utf-8")
    broken = tmp_path / "broken.toml"
    broken.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("gate_charge")), "utf-8")
    with pytest.raises(AirframeError, match=r"esc\.gate_charge missing"):
        load_airframe(broken)
    with pytest.raises(ScenarioError, match="no MOSFET figures"):
        Simulation(
            scenario_from_dict({"scenario": {"airframe": "paper"}, "powertrain": {"esc_losses": "mosfet"}})
        )
    with pytest.raises(ScenarioError, match="esc_losses"):
        scenario_from_dict({"scenario": {"airframe": "iris"}, "powertrain": {"esc_losses": "switched"}})
    assert math.isfinite(load_airframe("iris").esc.mosfet.r_ds_on_ohm)


@pytest.mark.parametrize("gamma", [0.6, 1.0, 1.7])
def test_nonlinear_speed_controller_power_law(gamma):
    """`[powertrain] esc_throttle_exponent = gamma`: the motor voltage is V_bus throttle^gamma at
    any throttle (gamma = 1: the linear averaged PWM), and the hover command (its inverse) still
    holds the vehicle: the vertical speed stays under 2 cm/s after 2 s."""
    from vehicle.layout import A_VMOT, X_CURRENT, X_ROTOR, X_VEL

    doc = {
        "scenario": {"airframe": "iris"},
        "initial": {"position_ned_m": [0.0, 0.0, -20.0]},
        "powertrain": {"esc_throttle_exponent": gamma, "battery": "ideal", "thermal": False},
    }
    sim = Simulation(scenario_from_dict(doc))
    for c in (0.2, 0.5, 0.9):
        sim.set_actuators([c] * 4, True)
        sim.step(1)
        assert sim.aux[A_VMOT] == pytest.approx(sim.aux[A_VBUS] * c**gamma, rel=1e-12)
    sim = Simulation(scenario_from_dict(doc))
    hp = sim.hover()
    assert hp.throttle == pytest.approx((hp.motor_voltage_v / hp.bus_voltage_v) ** (1.0 / gamma), rel=1e-12)
    sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s  # start in the hover, rotors spun up
    sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    sim.set_actuators([hp.throttle] * 4, True)
    sim.step(2000)
    assert abs(sim.x[X_VEL + 2]) < 0.02


@pytest.mark.parametrize("gamma", [1.0, 1.7])
def test_each_motor_gets_its_own_command_through_the_law(gamma):
    """Four different commands in one step: each motor's voltage is V_bus c_k^gamma with its own c_k
    (the kernel computes the commands once per step for the bus solve and the motors, with the
    linear law on a branch of its own: a command of one motor, or the law skipped, shows here)."""
    from vehicle.layout import A_VMOT, X_CURRENT, X_ROTOR

    doc = {
        "scenario": {"airframe": "iris"},
        "initial": {"position_ned_m": [0.0, 0.0, -20.0]},
        "powertrain": {"esc_throttle_exponent": gamma, "battery": "ideal", "thermal": False},
    }
    sim = Simulation(scenario_from_dict(doc))
    hp = sim.hover()
    sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    commands = [0.3, 0.55, 0.7, 0.85]
    sim.set_actuators(commands, True)
    sim.step(1)
    for k, c in enumerate(commands):
        assert sim.aux[A_VMOT + k] == pytest.approx(sim.aux[A_VBUS] * c**gamma, rel=1e-12), k


def test_throttle_exponent_is_checked_where_it_enters():
    """Out of range or not finite: one line naming the field and the allowed range."""
    for bad in (0.1, 6.0, float("nan")):
        with pytest.raises(ScenarioError, match=r"powertrain\.esc_throttle_exponent"):
            scenario_from_dict(
                {"scenario": {"airframe": "iris"}, "powertrain": {"esc_throttle_exponent": bad}}
            )
