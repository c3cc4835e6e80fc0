"""The limit kernel: the same physics as ``vehicle/kernel.py``, written as minimally as it can be.

What one physics step of the default quad (iris, fidelity 4) costs when nothing but the physics
runs: a 24-state model (position 3, velocity 3, quaternion 4, body rates 3, rotor speeds 4, motor
currents 4, charge drawn 1, the Thevenin pack's two RC voltages 2; the issue's "23 states" is the
same with one RC branch), the airframe's numbers taken from the real kernel's parameter vector,
one compiled call for the whole flight, no energy bookkeeping, no model switches, no outputs.
The split is the real kernel's, because it is the one that is stable at 1 kHz: the motor currents
advance with the exact RL solution (L/R = 0.33 ms: RK4 at 1 ms has |lambda dt| = 3 > 2.79 and
diverges), the pack's charge and RC branches with one Euler step, and the 17 mechanical states
with RK4 at the step-average motor torques. The bus voltage is solved once per step (the real
kernel iterates it twice, substeps, and checks brown-out and cut-off). The motor command is the
hover voltage over the bus voltage, computed in the loop, so the vehicle hovers for the whole run.

It then times, on the same machine in the same sitting, the real kernel as ``bench/rtf.py`` runs it
(``Simulation.step`` in 100-step calls with the hover trim refreshed in Python), the real kernel's
step driven as the limit kernel is (``vehicle.kernel.physics_step`` from one compiled loop, the
hover command computed in the loop: no Python per call, the like-for-like comparison), and the
endurance flight (``sitl endurance``: autopilot, sensors, monitor), and prints each as a fraction
of the limit.

    python bench/limit.py [--sim-seconds 120] [--repeat 5] [--no-flight] [--estimator ekf|truth]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402
from vehicle.kernel import SCRATCH_SIZE, physics_step  # noqa: E402
from vehicle.layout import (  # noqa: E402
    A_THROTTLE,
    A_VBUS,
    P_BAT_C1,
    P_BAT_C2,
    P_BAT_CAP,
    P_BAT_NS,
    P_BAT_R0,
    P_BAT_R1,
    P_BAT_R2,
    P_BAT_SOC0,
    P_CONV_ETA,
    P_DRAG_LIN,
    P_DRAG_QUAD,
    P_ESC_ETA,
    P_GRAVITY,
    P_INERTIA,
    P_LOAD_P,
    P_MASS,
    P_MOTOR_B,
    P_MOTOR_KE,
    P_MOTOR_L,
    P_MOTOR_R,
    P_MOTOR_TC,
    R_J,
    R_KQ,
    R_KT2,
    R_POS,
    R_SPIN,
)

N_STATES = 24
N_MECH = 17
FLIGHT_SIM_S = float("nan")  # the last timed flight's length [s]
LIMIT_REPEATS = 3  # limit-kernel flights before and after each timed part (see main)


@njit(cache=True, inline="always")
def _mech(y, dy, torque, k):
    """d/dt of the 17 mechanical states at the held motor torques (``k``: the packed constants)."""
    m, g, ixx, iyy, izz = k[0], k[1], k[2], k[3], k[4]
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    # body -> NED rotation
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qw * qz)
    r02 = 2 * (qx * qz + qw * qy)
    r10 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qw * qx)
    r20 = 2 * (qx * qz - qw * qy)
    r21 = 2 * (qy * qz + qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    vx, vy, vz = y[3], y[4], y[5]
    vbx = r00 * vx + r10 * vy + r20 * vz
    vby = r01 * vx + r11 * vy + r21 * vz
    vbz = r02 * vx + r12 * vy + r22 * vz
    fx = r20 * m * g - k[5] * vbx - k[8] * abs(vbx) * vbx
    fy = r21 * m * g - k[6] * vby - k[9] * abs(vby) * vby
    fz = r22 * m * g - k[7] * vbz - k[10] * abs(vbz) * vbz
    wx, wy, wz = y[10], y[11], y[12]
    mx = 0.0
    my = 0.0
    mz = 0.0
    hz = 0.0
    kt, kq, jr, b, tc = k[11], k[12], k[13], k[14], k[15]
    for i in range(4):
        w = y[13 + i]
        if w < 0.0:
            w = 0.0
        thrust = kt * w * w
        q_aero = kq * w * w
        tau_f = b * w + tc if w > 0.0 else 0.0
        px, py, spin = k[16 + 3 * i], k[17 + 3 * i], k[18 + 3 * i]
        fz -= thrust
        mx -= py * thrust
        my += px * thrust
        mz += spin * (torque[i] - tau_f)
        hz -= spin * jr * w
        dw = (torque[i] - tau_f - q_aero) / jr
        dy[13 + i] = 0.0 if (w <= 0.0 and dw < 0.0) else dw
    mx -= wy * hz
    my += wx * hz
    ax, ay, az = fx / m, fy / m, fz / m
    dy[0], dy[1], dy[2] = vx, vy, vz
    dy[3] = r00 * ax + r01 * ay + r02 * az
    dy[4] = r10 * ax + r11 * ay + r12 * az
    dy[5] = r20 * ax + r21 * ay + r22 * az
    dy[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dy[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    dy[8] = 0.5 * (qw * wy + qz * wx - qx * wz)
    dy[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    dy[10] = (mx + (iyy - izz) * wy * wz) / ixx  # Euler: I dw/dt = M - w x I w
    dy[11] = (my + (izz - ixx) * wz * wx) / iyy
    dy[12] = (mz + (ixx - iyy) * wx * wy) / izz


@njit(cache=True)
def limit_run(s, k, ocv_soc, ocv_cell, n, dt):
    """Fly ``n`` steps of ``dt`` [s] from state ``s`` (24 states) with constants ``k``; the min bus [V]."""
    k1 = np.empty(N_MECH)
    k2 = np.empty(N_MECH)
    k3 = np.empty(N_MECH)
    k4 = np.empty(N_MECH)
    y = np.empty(N_MECH)
    torque = np.empty(4)
    r_m, l_m, ke, eta_esc = k[28], k[29], k[30], k[31]
    ns, cap, soc0, r0, r1, c1, r2, c2 = k[32], k[33], k[34], k[35], k[36], k[37], k[38], k[39]
    p_conv, v_hover = k[40], k[41]
    decay = math.exp(-dt * r_m / l_m)
    tau = l_m / r_m
    v_bus = ns * 4.0
    v_min = 1e30
    nt = ocv_soc.shape[0]
    for _ in range(n):
        # pack: OCV from the table, EMF behind the RC branches
        soc = soc0 - s[21] / cap
        if soc < 0.0:
            soc = 0.0
        lo = 0
        hi = nt - 1
        while hi - lo > 1:  # bisection, as the real kernel's table lookup
            mid = (lo + hi) // 2
            if ocv_soc[mid] <= soc:
                lo = mid
            else:
                hi = mid
        wgt = (soc - ocv_soc[lo]) / (ocv_soc[lo + 1] - ocv_soc[lo])
        ocv = ns * (ocv_cell[lo] + wgt * (ocv_cell[lo + 1] - ocv_cell[lo]))
        emf = ocv - s[22] - s[23]
        # bus: constant-power ESCs and converter behind R0 (from the last step's currents)
        duty = v_hover / v_bus
        if duty > 1.0:
            duty = 1.0
        p_esc = 0.0
        for i in range(4):
            p_esc += duty * v_bus * s[17 + i] / eta_esc
        disc = emf * emf - 4.0 * r0 * (p_esc + p_conv)
        v_bus = 0.5 * (emf + math.sqrt(disc if disc > 0.0 else 0.0))
        if v_bus < v_min:
            v_min = v_bus
        # motors: exact RL step, step-average torque
        p_esc = 0.0
        for i in range(4):
            v_m = duty * v_bus
            i_ss = (v_m - ke * s[13 + i]) / r_m
            a = s[17 + i] - i_ss
            i_mean = i_ss + a * tau * (1.0 - decay) / dt
            s[17 + i] = i_ss + a * decay
            torque[i] = ke * i_mean
            p_esc += v_m * i_mean / eta_esc
        i_bat = (p_esc + p_conv) / v_bus
        s[21] += i_bat * dt
        s[22] += (i_bat / c1 - s[22] / (r1 * c1)) * dt
        s[23] += (i_bat / c2 - s[23] / (r2 * c2)) * dt
        # RK4 on the mechanical states
        for j in range(N_MECH):
            y[j] = s[j]
        _mech(y, k1, torque, k)
        for j in range(N_MECH):
            y[j] = s[j] + 0.5 * dt * k1[j]
        _mech(y, k2, torque, k)
        for j in range(N_MECH):
            y[j] = s[j] + 0.5 * dt * k2[j]
        _mech(y, k3, torque, k)
        for j in range(N_MECH):
            y[j] = s[j] + dt * k3[j]
        _mech(y, k4, torque, k)
        for j in range(N_MECH):
            s[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        qn = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
        for j in range(6, 10):
            s[j] /= qn
    return v_min


@njit(cache=True)
def kernel_loop_run(x, aux, p, rot, ocv_soc, ocv_v, t_us, dt_us, n, v_hover):
    """The real kernel's step ``n`` times from one compiled loop (``step_many``'s loop), with the
    limit kernel's command law: each step the throttle is the hover motor voltage ``v_hover`` [V]
    over the bus voltage, at most 1. Returns the end time [µs]."""
    scratch = np.zeros(SCRATCH_SIZE)
    dt = dt_us * 1e-6
    t = t_us
    for _ in range(n):
        v_bus = aux[A_VBUS]
        u = v_hover / v_bus if v_bus > v_hover else 1.0
        for k in range(4):
            aux[A_THROTTLE + k] = u
        physics_step(x, aux, p, rot, ocv_soc, ocv_v, t * 1e-6, dt, scratch)
        t += dt_us
    return t


def limit_setup() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """State, constants and OCV table of the hovering default quad, from the real kernel's arrays."""
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation

    sim = Simulation(load_scenario("hover"))
    p, rot = sim.p, sim.rot
    hp = sim.hover()
    inertia = p[P_INERTIA : P_INERTIA + 9].reshape(3, 3)
    k = np.zeros(42)
    k[0:5] = p[P_MASS], p[P_GRAVITY], inertia[0, 0], inertia[1, 1], inertia[2, 2]
    k[5:8] = p[P_DRAG_LIN : P_DRAG_LIN + 3]
    k[8:11] = p[P_DRAG_QUAD : P_DRAG_QUAD + 3]
    k[11:16] = rot[0, R_KT2], rot[0, R_KQ], rot[0, R_J], p[P_MOTOR_B], p[P_MOTOR_TC]
    for i in range(4):
        k[16 + 3 * i : 19 + 3 * i] = rot[i, R_POS], rot[i, R_POS + 1], rot[i, R_SPIN]
    k[28:32] = p[P_MOTOR_R], p[P_MOTOR_L], p[P_MOTOR_KE], p[P_ESC_ETA]
    k[32:36] = p[P_BAT_NS], p[P_BAT_CAP], p[P_BAT_SOC0], p[P_BAT_R0]
    k[36:40] = p[P_BAT_R1], p[P_BAT_C1], p[P_BAT_R2], p[P_BAT_C2]
    k[40] = p[P_LOAD_P] / p[P_CONV_ETA]
    k[41] = hp.motor_voltage_v
    s = np.zeros(N_STATES)
    s[2] = float(sim.x[2])
    s[6] = 1.0
    s[13:17] = hp.rotor_speed_rad_s
    s[17:21] = hp.motor_current_a
    return s, k, sim.ocv_soc.copy(), sim.ocv_v.copy(), sim.physics_dt_us * 1e-6


def time_limit(sim_seconds: float) -> float:
    """CPU seconds of the limit kernel for ``sim_seconds`` of hover (compiled outside the timing)."""
    s, k, ocv_soc, ocv_cell, dt = limit_setup()
    limit_run(s.copy(), k, ocv_soc, ocv_cell, 10, dt)
    n = int(round(sim_seconds / dt))
    t0 = time.process_time()
    limit_run(s, k, ocv_soc, ocv_cell, n, dt)
    cpu = time.process_time() - t0
    if abs(s[2] + 10.0) > 0.5:  # it must have hovered, or the figure means nothing
        raise RuntimeError(f"the limit kernel did not hover: altitude {-s[2]:.2f} m after {sim_seconds} s")
    return cpu


def time_kernel(sim_seconds: float) -> float:
    """CPU seconds of ``vehicle.kernel`` run as ``bench/rtf.py`` runs it (100-step calls, trim refreshed)."""
    from bench.rtf import TRIM_PERIOD_STEPS
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation
    from vehicle.layout import X_CURRENT, X_POS, X_ROTOR

    sim = Simulation(load_scenario("hover", {"duration": sim_seconds}))
    hp = sim.hover()
    sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    sim.set_actuators([hp.throttle] * 4, True)
    sim.step(10)
    n_total = int(round(sim_seconds * 1e6 / sim.physics_dt_us))
    done = 0
    t0 = time.process_time()
    while done < n_total:
        n = min(TRIM_PERIOD_STEPS, n_total - done)
        sim.step(n)
        sim.set_actuators([sim.hover().throttle] * 4, True)
        done += n
    cpu = time.process_time() - t0
    # airborne and finite is what makes the figure mean something (no ground contact, no divergence):
    # Simulation.hover() trims at the parts' reference temperature, so once the motors warm (k_e(T))
    # the open-loop vehicle climbs slowly (~130 m in 120 s; with [powertrain] thermal off it holds 10 m)
    alt = -float(sim.x[X_POS + 2])
    if not (math.isfinite(alt) and alt > 1.0):
        raise RuntimeError(f"the real kernel fell: altitude {alt:.2f} m after {sim_seconds} s")
    return cpu


def time_kernel_loop(sim_seconds: float) -> float:
    """CPU seconds of ``vehicle.kernel``'s step from one compiled loop, the hover command computed
    in it as the limit kernel computes its own (compiled outside the timing)."""
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation
    from vehicle.layout import X_CURRENT, X_POS, X_ROTOR

    sim = Simulation(load_scenario("hover", {"duration": sim_seconds}))
    hp = sim.hover()
    sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    sim.set_actuators([hp.throttle] * 4, True)
    args = (sim.x, sim.aux, sim.p, sim.rot, sim.ocv_soc, sim.ocv_v)
    t_us = kernel_loop_run(*args, 0, sim.physics_dt_us, 10, hp.motor_voltage_v)
    n_total = int(round(sim_seconds * 1e6 / sim.physics_dt_us))
    t0 = time.process_time()
    kernel_loop_run(*args, t_us, sim.physics_dt_us, n_total, hp.motor_voltage_v)
    cpu = time.process_time() - t0
    alt = -float(sim.x[X_POS + 2])
    if not (math.isfinite(alt) and alt > 1.0):  # airborne and finite, as time_kernel checks
        raise RuntimeError(f"the real kernel (one loop) fell: altitude {alt:.2f} m after {sim_seconds} s")
    return cpu


def time_flight(estimator: str | None = None) -> tuple[float, float]:
    """(simulated seconds, CPU seconds) of the ``sitl endurance`` flight of the bundled scenario
    (on ``estimator``, None: the scenario's, i.e. the default)."""
    from sitl.endurance import run_endurance
    from sitl.scenario import load_scenario

    over = {} if estimator is None else {"autopilot.estimator": estimator}
    run_endurance(load_scenario("endurance", {"duration": 5.0, **over}))  # compile/load outside the timing
    scenario = load_scenario("endurance", over)
    t0 = time.process_time()
    res = run_endurance(scenario)
    cpu = time.process_time() - t0
    global FLIGHT_SIM_S
    FLIGHT_SIM_S = res.sim_time_s
    return res.sim_time_s, cpu


def _median(values: list[float]) -> float:
    v = sorted(values)
    return 0.5 * (v[(len(v) - 1) // 2] + v[len(v) // 2])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=120.0, help="hover length [s]")
    parser.add_argument("--repeat", type=int, default=5, help="rounds (the machine may be shared)")
    parser.add_argument("--no-flight", action="store_true", help="skip the endurance flight")
    parser.add_argument(
        "--estimator", choices=("ekf", "truth"), default=None, help="the flight's (absent: the default)"
    )
    args = parser.parse_args()
    if not (args.repeat >= 1 and math.isfinite(args.sim_seconds) and 1.0 <= args.sim_seconds <= 3600.0):
        parser.error("--repeat must be >= 1 and --sim-seconds in [1, 3600]")
    from sitl.autopilot.estimator import DEFAULT_ESTIMATOR

    est = args.estimator or DEFAULT_ESTIMATOR
    print(machine_line() + f"; load average {os.getloadavg()[0]:.2f}")
    # this shared VM's speed drifts by up to 2x within seconds (the limit kernel's own 120 s hover,
    # timed 60 times in a row on a quiet machine: 1570x .. 3090x), so a ratio of parts timed far apart
    # (best of each, as this script first did) moved 26-52 % from run to run. Each part is timed
    # between two flights of the limit kernel and taken against their mean, and the median of the
    # rounds is printed with the range
    print(f"real-time factors per CPU second (process time); each part against the limit kernel flown just"
          f" before and after it; median of {args.repeat} rounds [min .. max]")  # fmt: skip
    sec = args.sim_seconds
    rounds: list[dict[str, float]] = []
    for _ in range(args.repeat):
        r: dict[str, float] = {}
        limits = [sec / (sum(time_limit(sec) for _ in range(LIMIT_REPEATS)) / LIMIT_REPEATS)]
        parts = [("kernel", lambda: sec / time_kernel(sec)), ("loop", lambda: sec / time_kernel_loop(sec))]
        if not args.no_flight:
            parts.append(("flight", lambda: (lambda f: f[0] / f[1])(time_flight(args.estimator))))
        for key, run in parts:
            r[key] = run()
            limits.append(sec / (sum(time_limit(sec) for _ in range(LIMIT_REPEATS)) / LIMIT_REPEATS))
            r[key + "_pct"] = 100 * r[key] / (0.5 * (limits[-2] + limits[-1]))
        r["limit"] = _median(limits)
        rounds.append(r)

    def figure(key: str) -> str:
        rtf = _median([r[key] for r in rounds])
        pct = [r[key + "_pct"] for r in rounds]
        return (f"real-time factor {rtf:.0f}x = {_median(pct):.1f} % of the limit "
                f"[{min(pct):.1f} .. {max(pct):.1f}]")  # fmt: skip

    rtf_lim = _median([r["limit"] for r in rounds])
    lims = [r["limit"] for r in rounds]
    print(
        f"limit kernel   {N_STATES}-state iris hover, 1 kHz, {sec:.0f} s: "
        f"{rtf_lim * 1000:,.0f} steps/s, real-time factor {rtf_lim:.0f}x [{min(lims):.0f} .. {max(lims):.0f}]"
    )
    print(f"physics alone  vehicle.kernel as bench/rtf.py runs it: {figure('kernel')} (target >= 30 %)")
    print(
        "physics alone  vehicle.kernel's step in one compiled loop, hover command computed in it "
        f"(as the limit kernel): {figure('loop')}"
    )
    if not args.no_flight:
        print(
            f"flight         sitl endurance ({est} estimator, autopilot, sensors, monitor), "
            f"{FLIGHT_SIM_S:.0f} s: {figure('flight')} (target >= 15 %)"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
