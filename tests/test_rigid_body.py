"""Rigid body and ground contact against analytic mechanics (vehicle/kernel.py, vehicle/contact.py).

Every test runs the real kernel (``vehicle.kernel.step_many``) on arrays built by
``vehicle.model.build_parameters``; where a test needs an idealised world (no drag, no gravity, no
ground) it zeroes the corresponding entries of ``p`` and says so.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.scenario import load_scenario
from sitl.simulation import Simulation
from vehicle.airframe import Airframe, load_airframe
from vehicle.kernel import step_many
from vehicle.layout import (
    A_IMPACT,
    A_IMPACT_N,
    A_ON_GROUND,
    A_THROTTLE,
    A_THRUST,
    P_ARMED,
    P_CM,
    P_CONTACT,
    P_DRAG_LIN,
    P_DRAG_QUAD,
    P_GRAVITY,
    P_INERTIA,
    P_MASS,
    P_MINV,
    P_THERMAL,
    X_CURRENT,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_ROTOR,
    X_VEL,
)
from vehicle.model import ModelChoice, build_parameters, hover_point, initial_aux, initial_state, pack_emf
from vehicle.rigid_body import inertia_about_reference, mass_matrix_inverse, quaternion_to_dcm

DT_US = 1000
DT = DT_US * 1e-6
FIDELITY_2 = ModelChoice(motor="dc", battery="ideal", converter="none")


def _arrays(airframe: Airframe, position=(0.0, 0.0, -100.0), on_ground=False, attitude=(0.0, 0.0, 0.0)):
    p, rot, ocv_soc, ocv_v = build_parameters(airframe, FIDELITY_2)
    p[P_THERMAL] = 0.0  # the closed forms hold the winding resistance constant (thermal: test_thermal)
    x = initial_state(position, attitude_euler_rad=attitude)
    aux = initial_aux(p, ocv_soc, ocv_v, on_ground)
    return x, aux, p, rot, ocv_soc, ocv_v


def _no_drag(p: np.ndarray) -> None:
    p[P_DRAG_LIN : P_DRAG_LIN + 3] = 0.0
    p[P_DRAG_QUAD : P_DRAG_QUAD + 3] = 0.0


def _set_inertia(p: np.ndarray, inertia_cm: np.ndarray) -> None:
    """Replace the body inertia about the CM, keeping mass and CM offset (parallel axis to O)."""
    c = p[P_CM : P_CM + 3].copy()
    i_ref = inertia_about_reference(p[P_MASS], inertia_cm, c)
    p[P_INERTIA : P_INERTIA + 9] = i_ref.reshape(9)
    p[P_MINV : P_MINV + 36] = mass_matrix_inverse(p[P_MASS], i_ref, c).reshape(36)


@pytest.mark.parametrize("name", ["iris", "paper"])
def test_free_fall_from_rest(name):
    """Disarmed, in the air, no drag: z(t) = z0 + g t^2 / 2 (NED, z down), x = y = 0, no rotation.

    The paper airframe's CM lies 0.0492 m below the reference point; gravity acts at the CM but a
    uniform field exerts no moment about the CM, so the body must not start to rotate either.
    RK4 integrates a constant acceleration exactly, so 1e-6 relative is a loose bound.
    """
    af = load_airframe(name)
    x, aux, p, rot, s, v = _arrays(af)
    _no_drag(p)
    z0 = x[X_POS + 2]
    step_many(x, aux, p, rot, s, v, 0, DT_US, 1000)
    t = 1.0
    g = p[P_GRAVITY]
    fallen = x[X_POS + 2] - z0
    assert fallen == pytest.approx(0.5 * g * t * t, rel=1e-6)
    assert x[X_VEL + 2] == pytest.approx(g * t, rel=1e-6)
    assert np.all(np.abs(x[X_POS : X_POS + 2]) < 1e-9)
    assert np.all(np.abs(x[X_OMEGA : X_OMEGA + 3]) < 1e-9)
    assert aux[A_ON_GROUND] == 0.0


def test_ground_drop_from_10_m(iris):
    """From h = 10 m at rest without drag the touchdown speed is sqrt(2 g h) = 14.0047 m/s.

    The vehicle must stop at z = 0 and never be below it (z <= 0 in NED at every step), the
    on-ground flag must be set exactly once (one touchdown), and the recorded impact speed
    aux[A_IMPACT] must match within 0.5 %. The fall takes sqrt(2 h / g) = 1.428 s.
    """
    x, aux, p, rot, s, v = _arrays(iris, position=(0.0, 0.0, -10.0))
    _no_drag(p)
    z = np.empty(3000)
    on_ground = np.empty(3000)
    t = 0
    for k in range(3000):
        t = step_many(x, aux, p, rot, s, v, t, DT_US, 1)
        z[k] = x[X_POS + 2]
        on_ground[k] = aux[A_ON_GROUND]
    h, g = 10.0, p[P_GRAVITY]
    assert z.max() <= 0.0, "the reference point went below the ground"
    assert z[-1] == 0.0 and np.all(x[X_VEL : X_VEL + 3] == 0.0)
    t_fall = math.sqrt(2.0 * h / g)
    first_contact = int(np.argmax(on_ground > 0.5))
    assert abs((first_contact + 1) * DT - t_fall) <= DT  # lands in the step that contains t_fall
    assert np.all(on_ground[first_contact:] == 1.0)
    assert aux[A_IMPACT_N] == 1.0
    v_impact = math.sqrt(2.0 * g * h)
    assert aux[A_IMPACT] == pytest.approx(v_impact, rel=5e-3)


def test_drop_scenario_lands_with_sqrt_2gh(iris):
    """The bundled ``drop`` scenario through :class:`Simulation`, with the body drag zeroed.

    With the airframe's drag the impact is slower (terminal-velocity effect, ~15 % at 10 m), so the
    analytic sqrt(2 g h) only holds once drag is removed.
    """
    sim = Simulation(load_scenario("drop"))
    _no_drag(sim.p)
    h = -sim.x[X_POS + 2]
    sim.step(3000)
    s = sim.summary()
    assert s["touchdowns"] == 1
    assert s["final_altitude_m"] == 0.0
    assert sim.truth().on_ground
    assert s["impact_speed_m_s"] == pytest.approx(math.sqrt(2.0 * sim.p[P_GRAVITY] * h), rel=5e-3)


@pytest.mark.parametrize("name", ["iris", "paper"])
def test_hover_equilibrium(name):
    """At the ``hover_point`` command on an ideal battery, thrust = weight and the vehicle stays put.

    Hover point: T_i = m g / 4 = k_T w^2, k_e i = k_Q w^2 + b w + tau_c, v = R i + k_e w, and the
    ESC command is v / V_bus (or v / V_ref for the paper's speed controller). With the rotors and
    currents primed at w and i the kernel must hold them: sum of thrusts within 1e-3 of the weight
    and a vertical drift below 5 cm over 10 s (an error of 1e-3 in thrust would drift
    0.5 * 1e-3 g * 100 = 0.49 m, so this bound is ten times tighter than the thrust bound).
    """
    af = load_airframe(name)
    x, aux, p, rot, s, v = _arrays(af, position=(0.0, 0.0, -10.0))
    hp = hover_point(p, rot, pack_emf(p, s, v, 1.0))
    x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    aux[A_THROTTLE : A_THROTTLE + 4] = hp.throttle
    p[P_ARMED] = 1.0
    assert 0.0 < hp.throttle < 1.0
    weight = p[P_MASS] * p[P_GRAVITY]
    t = step_many(x, aux, p, rot, s, v, 0, DT_US, 1)
    assert aux[A_THRUST : A_THRUST + 4].sum() == pytest.approx(weight, rel=1e-3)
    step_many(x, aux, p, rot, s, v, t, DT_US, 9999)
    assert aux[A_THRUST : A_THRUST + 4].sum() == pytest.approx(weight, rel=1e-3)
    assert abs(x[X_POS + 2] - (-10.0)) < 0.05
    assert np.linalg.norm(x[X_POS : X_POS + 2]) < 0.05
    assert np.all(np.abs(x[X_ROTOR : X_ROTOR + 4] / hp.rotor_speed_rad_s - 1.0) < 1e-3)


TILTED_INERTIA = np.array([[0.03, 0.004, -0.002], [0.004, 0.025, 0.001], [-0.002, 0.001, 0.05]])


@pytest.mark.parametrize(
    "name, inertia",
    [("iris", None), ("paper", None), ("iris", TILTED_INERTIA), ("paper", TILTED_INERTIA)],
    ids=["iris-principal", "paper-principal", "iris-full-tensor", "paper-full-tensor"],
)
def test_torque_free_rotation_conserves_momentum(name, inertia):
    """No gravity, no ground, rotors stopped, no drag: Euler's equations with zero torque.

    The angular momentum about the CM in the world frame, L = R I_cm w, is constant and so is the
    rotational energy E = w . I_cm w / 2. The spin w = (1, 2, 0.5) rad/s is about no principal
    axis (and the full-tensor case has off-diagonal products of inertia), so the body tumbles and
    w(t) itself changes; only L and E are invariants. The paper airframe's CM offset from the
    reference point must not change this (the mass matrix about O couples translation): the CM
    velocity v_O + R (w x c) must stay constant as well. Checked to 1e-6 over 10 s.
    """
    af = load_airframe(name)
    x, aux, p, rot, s, v = _arrays(af, position=(0.0, 0.0, -10.0), attitude=(0.3, -0.2, 1.0))
    _no_drag(p)
    p[P_GRAVITY] = 0.0
    p[P_CONTACT] = 0.0
    i_cm = af.body.inertia_cm_kg_m2 if inertia is None else inertia
    _set_inertia(p, i_cm)
    c = p[P_CM : P_CM + 3].copy()
    x[X_OMEGA : X_OMEGA + 3] = (1.0, 2.0, 0.5)

    def invariants():
        r = quaternion_to_dcm(x[X_QUAT : X_QUAT + 4].copy())
        w = x[X_OMEGA : X_OMEGA + 3]
        return r @ i_cm @ w, 0.5 * w @ i_cm @ w, x[X_VEL : X_VEL + 3] + r @ np.cross(w, c)

    l0, e0, v0 = invariants()
    w0 = x[X_OMEGA : X_OMEGA + 3].copy()
    t = 0
    for _ in range(100):
        t = step_many(x, aux, p, rot, s, v, t, DT_US, 100)
        l1, e1, v1 = invariants()
        assert np.linalg.norm(l1 - l0) <= 1e-6 * np.linalg.norm(l0)
        assert e1 == pytest.approx(e0, rel=1e-6)
        assert np.linalg.norm(v1 - v0) < 1e-6
    assert np.linalg.norm(x[X_OMEGA : X_OMEGA + 3] - w0) > 0.1  # it did tumble: a non-trivial test


def test_cm_below_thrust_line_gives_no_pendulum_torque(paper):
    """Paper airframe (CM 0.0492 m below the rotor plane), tilted 5 deg, four equal thrusts = weight.

    The thrusts act along -z_body at the hubs and the CM lies on the body z axis through the
    reference point, so the total thrust line passes through the CM: no moment about the CM, and a
    uniform gravity field adds none either. In vacuum (the library has no body drag) the body must
    therefore NOT swing back like a pendulum: the angular acceleration is zero and the attitude is
    kept while the CM accelerates sideways at g sin(phi). (A pendulum-like restoring
    moment from a low CM needs aerodynamic forces acting above the CM; a kernel that applied
    gravity at the CM but the thrust "about the CM" inconsistently would show one here.)
    """
    phi = math.radians(5.0)
    x, aux, p, rot, s, v = _arrays(paper, position=(0.0, 0.0, -50.0), attitude=(phi, 0.0, 0.0))
    hp = hover_point(p, rot, pack_emf(p, s, v, 1.0))
    x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    aux[A_THROTTLE : A_THROTTLE + 4] = hp.throttle
    p[P_ARMED] = 1.0
    step_many(x, aux, p, rot, s, v, 0, DT_US, 500)
    assert np.all(np.abs(x[X_OMEGA : X_OMEGA + 3]) < 1e-6)
    # sideways: a_y = T_tot sin(phi) / m = g sin(phi) toward +y (east) for a right-side-down roll, t = 0.5 s
    assert x[X_VEL + 1] > 0.0
    assert x[X_VEL + 1] == pytest.approx(p[P_GRAVITY] * math.sin(phi) * 0.5, rel=2e-2)


def test_lateral_cm_offset_rolls_toward_the_heavy_side(paper):
    """Sign check of the CM-offset moment: CM moved d = 2 cm to the right (+y body), equal thrusts.

    About the CM, the thrust T_tot = m g acting at the reference point (d to the left of the CM)
    along -z_body gives M_x = (-d) * (-T_tot) = + d m g: a positive roll rate (right side down)
    with alpha_x = d m g / I_xx,cm at the first instant (w = 0, net force zero, so the CM does
    not accelerate and the moment about O equals the moment about the CM).
    """
    x, aux, p, rot, s, v = _arrays(paper, position=(0.0, 0.0, -50.0))
    d = 0.02
    c = np.array([0.0, d, 0.0])
    i_cm = paper.body.inertia_cm_kg_m2
    p[P_CM : P_CM + 3] = c
    _set_inertia(p, i_cm)
    hp = hover_point(p, rot, pack_emf(p, s, v, 1.0))
    x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    aux[A_THROTTLE : A_THROTTLE + 4] = hp.throttle
    p[P_ARMED] = 1.0
    step_many(x, aux, p, rot, s, v, 0, DT_US, 1)
    alpha_x = x[X_OMEGA] / DT
    assert alpha_x > 0.0
    assert alpha_x == pytest.approx(d * p[P_MASS] * p[P_GRAVITY] / i_cm[0, 0], rel=1e-2)
