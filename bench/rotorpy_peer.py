"""Peer benchmark: RotorPy's own Multirotor + SE3Control hover loop.

RotorPy (https://pypi.org/project/rotorpy/) is an optional dependency of this
benchmark only: ``pip install rotorpy``.  Its import is deferred to call time
so that importing this module never requires it.

The loop is the one RotorPy users write (and the one ``rotorpy.simulate``
runs, minus sensors/estimator/wind bookkeeping)::

    flat    = trajectory.update(t)
    control = controller.update(t, state, flat)
    state   = vehicle.step(state, control, dt)

Integrator notes (rotorpy 3.0.0): the numpy ``Multirotor`` integrates every
step with ``scipy.integrate.solve_ivp``; its only integrator knob is
``integrator_kwargs`` (default ``{'method': 'RK45'}``), i.e. adaptive methods
only.  The fixed-step ``integrator='rk4'`` option exists solely on
``BatchedMultirotor`` (torch + torchdiffeq, the ``rotorpy[batched]`` extra),
which is not the single-vehicle numpy path and is not measured here.  As the
fastest option the numpy class offers we also time ``solve_ivp`` with
``RK23`` (cheapest explicit adaptive method).
"""

from __future__ import annotations

import platform
import sys
import time

import numpy as np

# Hover target and initial offset from it (m).  A small offset makes the
# final position error a real convergence check rather than 0 by construction.
_TARGET = (0.0, 0.0, 0.0)
_START_OFFSET = (0.05, 0.05, -0.05)


def _import_rotorpy():
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.trajectories.hover_traj import HoverTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as exc:  # pragma: no cover - depends on environment
        raise RuntimeError("rotorpy not installed: pip install rotorpy") from exc
    try:
        from importlib.metadata import version

        ver = version("rotorpy")
    except Exception:  # pragma: no cover
        import rotorpy

        ver = str(getattr(rotorpy, "__version__", "unknown"))
    return Multirotor, quad_params, SE3Control, HoverTraj, ver


def _hover_once(sim_seconds, dt, integrator_kwargs, max_wall_s):
    """One plain RotorPy hover loop. Stops early (and says so) past max_wall_s."""
    Multirotor, quad_params, SE3Control, HoverTraj, _ = _import_rotorpy()

    target = np.array(_TARGET, dtype=float)
    k_eta = quad_params["k_eta"]
    w_hover = float(np.sqrt(quad_params["mass"] * 9.81 / (quad_params["num_rotors"] * k_eta)))
    initial_state = {
        "x": target + np.array(_START_OFFSET, dtype=float),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),  # [i, j, k, w]
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(quad_params["num_rotors"], w_hover),
    }
    vehicle = Multirotor(
        quad_params,
        initial_state=initial_state,
        control_abstraction="cmd_motor_speeds",
        integrator_kwargs=integrator_kwargs,  # None -> RotorPy default (RK45)
    )
    controller = SE3Control(quad_params)
    trajectory = HoverTraj(x0=target)

    n_steps = int(round(sim_seconds / dt))
    state = {k: np.array(v, copy=True) for k, v in initial_state.items()}
    t = 0.0
    steps = 0
    check_every = 200
    t0 = time.perf_counter()
    for i in range(n_steps):
        flat = trajectory.update(t)
        control = controller.update(t, state, flat)
        state = vehicle.step(state, control, dt)
        t += dt
        steps += 1
        if (i + 1) % check_every == 0 and time.perf_counter() - t0 > max_wall_s:
            break
    wall = time.perf_counter() - t0

    sim_run = steps * dt
    sps = steps / wall
    return {
        "steps": steps,
        "sim_seconds_run": sim_run,
        "truncated": steps < n_steps,
        "wall_s": wall,
        "steps_per_s": sps,
        "rtf": sim_run / wall,
        # what the full requested sim_seconds would take, from measured steps/s
        "wall_s_projected": n_steps / sps,
        "final_pos_err_m": float(np.linalg.norm(state["x"] - target)),
        "initial_pos_err_m": float(np.linalg.norm(_START_OFFSET)),
    }


def run_rotorpy_hover(
    sim_seconds: float = 10.0, dt: float = 0.001, *, max_wall_s: float = 60.0, alternatives: bool = True
) -> dict:
    """Hover RotorPy's Multirotor (crazyflie params) under its SE3Control at dt; returns
    {'steps': int, 'wall_s': float, 'steps_per_s': float, 'rtf': float, 'version': str,
     'final_pos_err_m': float}.

    Top-level figures are for RotorPy's default integrator (solve_ivp RK45).
    Extra keys: '*_default' duplicates plus '*_rk23' for the fastest option the
    numpy Multirotor offers (it has no fixed-step integrator; see module doc).
    A run longer than ``max_wall_s`` wall seconds is cut short; 'truncated',
    'sim_seconds_run' and 'wall_s_projected' then say so (steps/s and rtf are
    length-independent).
    """
    *_, ver = _import_rotorpy()
    np.random.seed(0)  # crazyflie motor_noise_std is 0, but be deterministic anyway

    res = _hover_once(sim_seconds, dt, None, max_wall_s)
    out = dict(res)
    out.update(
        {
            "version": ver,
            "dt": dt,
            "sim_seconds": sim_seconds,
            "integrator_default": "solve_ivp RK45",
            "fixed_step_available": False,
            "rtf_default": res["rtf"],
            "steps_per_s_default": res["steps_per_s"],
            "final_pos_err_m_default": res["final_pos_err_m"],
        }
    )
    if alternatives:
        alt = _hover_once(sim_seconds, dt, {"method": "RK23"}, max_wall_s)
        out.update(
            {
                "rtf_rk23": alt["rtf"],
                "steps_per_s_rk23": alt["steps_per_s"],
                "wall_s_rk23": alt["wall_s"],
                "steps_rk23": alt["steps"],
                "truncated_rk23": alt["truncated"],
                "final_pos_err_m_rk23": alt["final_pos_err_m"],
            }
        )
    return out


def _cpu_name() -> str:
    name = platform.processor()
    if not name or name == platform.machine():
        try:
            with open("/proc/cpuinfo") as f:
                for line in f:
                    if line.startswith("model name"):
                        return line.split(":", 1)[1].strip()
        except OSError:
            pass
    return name or platform.machine()


if __name__ == "__main__":
    r = run_rotorpy_hover()
    print(
        f"machine : processor={platform.processor()!r} cpu={_cpu_name()!r} "
        f"({platform.machine()}, {platform.system()})"
    )
    print(f"python  : {sys.version.split()[0]}  numpy {np.__version__}")
    print(
        f"rotorpy : {r['version']}  (crazyflie params, SE3Control, HoverTraj, "
        f"dt={r['dt']} s, sim={r['sim_seconds']} s)"
    )
    print()
    hdr = (
        f"{'integrator':<18}{'steps':>8}{'wall_s':>9}{'steps/s':>10}{'rtf':>8}{'final_err_m':>14}{'trunc':>7}"
    )
    print(hdr)
    print("-" * len(hdr))
    print(
        f"{'RK45 (default)':<18}{r['steps']:>8d}{r['wall_s']:>9.3f}{r['steps_per_s']:>10.1f}"
        f"{r['rtf']:>8.3f}{r['final_pos_err_m']:>14.3e}{str(r['truncated']):>7}"
    )
    if "rtf_rk23" in r:
        print(
            f"{'RK23':<18}{r['steps_rk23']:>8d}{r['wall_s_rk23']:>9.3f}{r['steps_per_s_rk23']:>10.1f}"
            f"{r['rtf_rk23']:>8.3f}{r['final_pos_err_m_rk23']:>14.3e}{str(r['truncated_rk23']):>7}"
        )
    print()
    print(
        f"initial offset {r['initial_pos_err_m']:.4f} m; no fixed-step integrator in numpy "
        f"Multirotor (rk4 only in torch BatchedMultirotor)"
    )
