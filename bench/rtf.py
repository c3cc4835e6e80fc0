"""Real-time factor of the physics alone: the default quad hovering on its full powertrain.

Thevenin battery, PM DC motors, averaged DC/DC converter and avionics loads (fidelity 4 of the
default ``iris`` airframe), 1 kHz physics, 600 s of simulated time. The motor command is the hover
trim, refreshed at 10 Hz from the pack voltage so the vehicle stays airborne (a constant command
would sink as the pack sags); no sensors, autopilot or logging run. RotorPy (PyPI ``rotorpy``,
crazyflie Multirotor + SE3Control, dt = 1 ms) runs in the same process for the ratio.

    python bench/rtf.py [--sim-seconds 600] [--no-peer]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402
from sitl.simulation import Simulation  # noqa: E402
from vehicle.layout import X_CURRENT, X_POS, X_ROTOR  # noqa: E402

TRIM_PERIOD_STEPS = 100  # 10 Hz at 1 kHz


def run_hover(sim_seconds: float) -> dict:
    """Fly the hover and return steps, wall time, steps/s and the real-time factor."""
    scenario = load_scenario("hover", {"duration": sim_seconds})
    sim = Simulation(scenario)
    hp = sim.hover()
    sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
    sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
    sim.set_actuators([hp.throttle] * 4, True)
    sim.step(10)  # compile (or load the cached kernel) outside the timed region
    n_total = int(round(sim_seconds * 1e6 / sim.physics_dt_us))
    done = 0
    t0 = time.perf_counter()
    while done < n_total:
        n = min(TRIM_PERIOD_STEPS, n_total - done)
        sim.step(n)
        sim.set_actuators([sim.hover().throttle] * 4, True)
        done += n
    wall = time.perf_counter() - t0
    return {
        "steps": done,
        "wall_s": wall,
        "steps_per_s": done / wall,
        "rtf": done * sim.physics_dt_us * 1e-6 / wall,
        "final_altitude_m": -float(sim.x[X_POS + 2]),
        "final_soc": sim.soc,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=600.0)
    parser.add_argument("--peer-seconds", type=float, default=5.0, help="RotorPy sim length [s]")
    parser.add_argument("--no-peer", action="store_true", help="skip RotorPy")
    args = parser.parse_args()
    print(machine_line())
    ours = run_hover(args.sim_seconds)
    print(
        f"quadsitl  iris hover, fidelity 4 (Thevenin + PM DC + averaged DC/DC + loads), 1 kHz, "
        f"{args.sim_seconds:.0f} s sim: {ours['steps']} steps in {ours['wall_s']:.3f} s wall -> "
        f"{ours['steps_per_s']:,.0f} steps/s, real-time factor {ours['rtf']:.0f}x "
        f"(final altitude {ours['final_altitude_m']:.2f} m, SoC {100 * ours['final_soc']:.1f} %)"
    )
    if not args.no_peer:
        try:
            from bench.rotorpy_peer import run_rotorpy_hover

            peer = run_rotorpy_hover(args.peer_seconds, 0.001, alternatives=False)
            print(
                f"rotorpy   {peer['version']} crazyflie Multirotor + SE3Control, dt 1 ms, "
                f"{peer['sim_seconds_run']:.1f} s sim: {peer['steps_per_s']:,.0f} steps/s, "
                f"real-time factor {peer['rtf']:.2f}x"
            )
            print(f"ratio     quadsitl / rotorpy = {ours['steps_per_s'] / peer['steps_per_s']:.0f}x steps/s")
        except RuntimeError as exc:
            print(f"rotorpy   not run: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
