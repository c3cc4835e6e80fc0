"""PM DC motor against closed forms (powertrain/motor.py through vehicle/kernel.py).

Motor model: v = R i + L di/dt + k_e w, J dw/dt = k_e i - b w - tau_c - k_Q w^2 (k_t = k_e, SI).
The ESC applies v = d V_bus; on the ideal battery V_bus is the pack's ideal voltage and the ESC is
lossless, so the motor terminal voltage is known exactly.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from powertrain.motor import rl_exact_step
from vehicle.airframe import Airframe, bundled_airframe_path, load_airframe
from vehicle.kernel import step_many
from vehicle.layout import (
    A_IMOT,
    A_THROTTLE,
    A_VMOT,
    P_ARMED,
    P_BAT_VIDEAL,
    P_CONTACT,
    P_ESC_VREF,
    P_GRAVITY,
    P_MOTOR_B,
    P_MOTOR_KE,
    P_MOTOR_L,
    P_MOTOR_R,
    P_MOTOR_TC,
    P_THERMAL,
    R_J,
    R_KQ,
    X_CURRENT,
    X_ROTOR,
)
from vehicle.model import ModelChoice, build_parameters, initial_aux, initial_state

DT_US = 1000
DT = DT_US * 1e-6
IDEAL_SOURCE = ModelChoice(motor="dc", battery="ideal", converter="none")


def _arrays(airframe: Airframe, throttle: float):
    """Free-floating vehicle (no gravity, no ground) with all four ESCs at ``throttle``."""
    p, rot, s, v = build_parameters(airframe, IDEAL_SOURCE)
    p[P_THERMAL] = 0.0  # the closed forms hold the winding resistance constant (thermal: test_thermal)
    p[P_GRAVITY] = 0.0
    p[P_CONTACT] = 0.0
    p[P_ARMED] = 1.0
    x = initial_state((0.0, 0.0, -10.0))
    aux = initial_aux(p, s, v, False)
    aux[A_THROTTLE : A_THROTTLE + 4] = throttle
    return x, aux, p, rot, s, v


def _motor_voltage(p: np.ndarray, throttle: float) -> float:
    v_bus = p[P_BAT_VIDEAL]
    duty = throttle * p[P_ESC_VREF] / v_bus if p[P_ESC_VREF] > 0.0 else throttle
    return min(duty, 1.0) * v_bus


@pytest.mark.parametrize("name, throttle", [("iris", 0.5), ("iris", 0.8), ("paper", 0.3)])
def test_steady_current_and_speed_match_closed_form(name, throttle):
    """Steady state: di/dt = 0 and dw/dt = 0 give two equations in (i, w):

        v = R i + k_e w                       (electrical)
        k_e i = k_Q w^2 + b w + tau_c         (mechanical)

    Eliminating i = (v - k_e w) / R leaves f(w) = k_e (v - k_e w) / R - k_Q w^2 - b w - tau_c = 0,
    which has one root in (0, v / k_e) (f(0) > 0 for v > R tau_c / k_e, f(v / k_e) < 0): solved with
    Brent's method. The kernel, after 3 s (> 20 mechanical time constants), must agree within 0.1 %.
    """
    af = load_airframe(name)
    x, aux, p, rot, s, v = _arrays(af, throttle)
    r, ke, b, tc, kq = p[P_MOTOR_R], p[P_MOTOR_KE], p[P_MOTOR_B], p[P_MOTOR_TC], rot[0, R_KQ]
    v_m = _motor_voltage(p, throttle)

    def f(w: float) -> float:
        return ke * (v_m - ke * w) / r - kq * w * w - b * w - tc

    w_ss = brentq(f, 0.0, v_m / ke, xtol=1e-12)
    i_ss = (v_m - ke * w_ss) / r
    step_many(x, aux, p, rot, s, v, 0, DT_US, 3000)
    for k in range(4):
        assert aux[A_VMOT + k] == pytest.approx(v_m, rel=1e-9)
        assert x[X_ROTOR + k] == pytest.approx(w_ss, rel=1e-3)
        assert x[X_CURRENT + k] == pytest.approx(i_ss, rel=1e-3)
        assert aux[A_IMOT + k] == pytest.approx(i_ss, rel=1e-3)


def _airframe_with_inductance(tmp_path: Path, inductance_h: float) -> Airframe:
    text = bundled_airframe_path("iris").read_text()
    old = 'inductance = { value = 40e-6, unit = "H"'
    assert old in text
    path = tmp_path / "iris_l.toml"
    path.write_text(text.replace(old, f'inductance = {{ value = {inductance_h!r}, unit = "H"'))
    return load_airframe(path)


def test_rl_step_response_time_constant(tmp_path):
    """Rotor held (spin inertia 1e6 kg m^2, so w stays ~0 and the back-EMF ~0): a voltage step V
    on the winding gives i(t) = (V / R) (1 - exp(-t R / L)).

    With L = 4.8 mH and R = 0.12 ohm, tau = L / R = 40 ms = 40 physics steps, so the response is
    resolved at 1 kHz: i(tau) = 0.6321 V/R and i(3 tau) = 0.9502 V/R, each within 0.5 %.
    (Back-EMF check: k_e i t / J = 0.0104 * 46 * 0.12 / 1e6 ~ 6e-8 rad/s, negligible.)
    """
    af = _airframe_with_inductance(tmp_path, 4.8e-3)
    x, aux, p, rot, s, v = _arrays(af, 0.5)
    rot[:, R_J] = 1e6
    r, tau = p[P_MOTOR_R], p[P_MOTOR_L] / p[P_MOTOR_R]
    assert tau == pytest.approx(0.040)
    i_inf = _motor_voltage(p, 0.5) / r
    t = 0
    currents = []
    for _ in range(120):
        t = step_many(x, aux, p, rot, s, v, t, DT_US, 1)
        currents.append(x[X_CURRENT])
    for n_tau in (1, 3):
        k = round(n_tau * tau / DT) - 1
        expected = i_inf * (1.0 - math.exp(-n_tau))
        assert currents[k] == pytest.approx(expected, rel=5e-3)
    assert np.all(np.diff(currents) > 0.0)


def test_rl_with_default_iris_inductance_is_stable():
    """Default iris winding: L = 40 uH, tau = L / R = 0.33 ms < dt = 1 ms (a stiff step).

    The exact RL update must neither overshoot nor oscillate: the current rises monotonically to
    V / R, with i(1 ms) = (V/R)(1 - e^{-3}) = 0.950 V/R, and the step-average current of the first
    step is (V/R)(1 - (tau/dt)(1 - e^{-dt/tau})) = 0.683 V/R (mean of the exponential rise).
    """
    af = load_airframe("iris")
    x, aux, p, rot, s, v = _arrays(af, 0.5)
    rot[:, R_J] = 1e6
    r, tau = p[P_MOTOR_R], p[P_MOTOR_L] / p[P_MOTOR_R]
    assert tau < DT
    i_inf = _motor_voltage(p, 0.5) / r
    t = step_many(x, aux, p, rot, s, v, 0, DT_US, 1)
    assert x[X_CURRENT] == pytest.approx(i_inf * (1.0 - math.exp(-DT / tau)), rel=1e-6)
    assert aux[A_IMOT] == pytest.approx(i_inf * (1.0 - tau / DT * (1.0 - math.exp(-DT / tau))), rel=1e-6)
    currents = []
    for _ in range(50):
        t = step_many(x, aux, p, rot, s, v, t, DT_US, 1)
        currents.append(x[X_CURRENT])
    assert np.all(np.diff(currents) >= -1e-9 * i_inf)
    assert max(currents) <= i_inf * (1.0 + 1e-9)
    assert currents[-1] == pytest.approx(i_inf, rel=1e-6)


def _numerical_rl(i0: float, v: float, r: float, ell: float, dt: float, n: int = 200_000):
    """Reference: RK4 on L di/dt = v - R i with the diode clamp i >= 0, trapezoid integrals."""
    h = dt / n
    i = i0
    ts = np.empty(n + 1)
    ts[0] = i
    for k in range(n):
        f = lambda c: (v - r * c) / ell  # noqa: E731
        k1 = f(i)
        k2 = f(i + 0.5 * h * k1)
        k3 = f(i + 0.5 * h * k2)
        k4 = f(i + h * k3)
        i = max(0.0, i + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
        ts[k + 1] = i
    mean = np.trapezoid(ts, dx=h) / dt
    sq = np.trapezoid(ts * ts, dx=h)
    return ts[-1], mean, sq


@pytest.mark.parametrize(
    "i0, v, r, ell, dt",
    [
        (0.0, 6.0, 0.12, 40e-6, 1e-3),  # stiff rise from zero
        (5.0, 6.0, 0.12, 5e-3, 1e-3),  # slow rise from a non-zero current
        (60.0, 3.0, 0.12, 5e-3, 1e-3),  # decay towards a lower positive current
        (10.0, -5.0, 0.1, 1e-3, 5e-3),  # reversing drive: the current reaches zero at 1.82 ms and stays
        (10.0, -5.0, 0.1, 1e-3, 1e-3),  # reversing drive, zero not reached within the step
    ],
)
def test_rl_exact_step_against_numerical_integration(i0, v, r, ell, dt):
    """``rl_exact_step`` returns (i_end, mean current, integral of i^2) of L di/dt = v - R i.

    Closed form: i(t) = i_ss + (i0 - i_ss) e^{-t/tau}, i_ss = v / R, tau = L / R, clamped at zero
    from t0 = tau ln((i0 - i_ss) / -i_ss) when the drive is negative. Compared with a 200 000-step
    RK4 integration of the clamped ODE and trapezoid integrals, to 1e-6 relative.
    """
    i1, mean, sq = rl_exact_step(i0, v, r, ell, dt)
    ref_i1, ref_mean, ref_sq = _numerical_rl(i0, v, r, ell, dt)
    assert i1 == pytest.approx(ref_i1, rel=1e-6, abs=1e-9)
    assert mean == pytest.approx(ref_mean, rel=1e-6, abs=1e-9)
    assert sq == pytest.approx(ref_sq, rel=1e-6, abs=1e-12)
    if v < 0.0:
        t0 = ell / r * math.log((i0 - v / r) / (-v / r))
        if t0 < dt:
            assert i1 == 0.0


def test_rl_exact_step_current_never_negative():
    """The ESC bridge is unidirectional: for any start current >= 0 and any drive (also strongly
    negative, i.e. back-EMF above the terminal voltage) the end and mean current are >= 0, and a
    winding at zero current with a negative drive stays at exactly zero."""
    rng = np.random.default_rng(2)
    for _ in range(2000):
        i0 = float(rng.uniform(0.0, 80.0))
        v = float(rng.uniform(-20.0, 20.0))
        r = float(rng.uniform(0.02, 1.0))
        ell = float(10.0 ** rng.uniform(-6.0, -2.0))
        dt = float(10.0 ** rng.uniform(-5.0, -2.0))
        i1, mean, sq = rl_exact_step(i0, v, r, ell, dt)
        assert i1 >= 0.0 and mean >= 0.0 and sq >= 0.0
        assert mean <= max(i0, v / r) + 1e-9
    assert rl_exact_step(0.0, -3.0, 0.1, 1e-4, 1e-3) == (0.0, 0.0, 0.0)


def test_rl_exact_step_resistive_limit():
    """L = 0: the current jumps to v / R (or 0 for a negative drive) and the integral is i^2 dt."""
    assert rl_exact_step(3.0, 6.0, 0.5, 0.0, 1e-3) == pytest.approx((12.0, 12.0, 144.0 * 1e-3))
    assert rl_exact_step(3.0, -6.0, 0.5, 0.0, 1e-3) == (0.0, 0.0, 0.0)
