"""Real-time factor of the endurance flight: default quad, full powertrain, embedded autopilot.

The bundled ``endurance`` scenario (iris, fidelity 4: Thevenin pack, PM DC motors, averaged DC/DC,
loads; 1 kHz physics) is flown by the embedded autopilot at 250 Hz (attitude + rate + mixer every
step, mode logic + position/velocity at 50 Hz), sensors sampled and HIL records built every step,
from takeoff until the battery failsafe has landed and disarmed it. Prints the real-time factor and
the cost of each part of one 250 Hz control step, measured in isolation on the flying vehicle.
The machine may be shared: repeat (``--repeat``) and compare ratios, not absolute numbers.

    python bench/endurance.py [--repeat 2] [--parts-only] [--estimator ekf|truth]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402
from sitl.autopilot import control as C  # noqa: E402
from sitl.autopilot.estimator import ESTIMATORS  # noqa: E402
from sitl.embedded import EmbeddedAutopilotBackend  # noqa: E402
from sitl.endurance import format_report, run_endurance  # noqa: E402
from sitl.messages import build_hil_state_quaternion, build_messages  # noqa: E402
from sitl.runner import backend_task  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402
from sitl.scheduler import Scheduler  # noqa: E402
from sitl.simulation import Simulation  # noqa: E402

TARGET_RTF = 300.0


def _per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def parts(n: int = 20000) -> dict[str, float]:
    """Cost [µs] of each part of one 250 Hz step, on a vehicle hovering at 5 m."""
    sim = Simulation(load_scenario("endurance"))
    be = EmbeddedAutopilotBackend(sim)
    sched = Scheduler(sim)
    sched.every(250, backend_task(be, sim))
    sched.run_until(8_000_000)  # airborne, holding
    ap = be.autopilot
    sample = sim.sample_sensors()
    hs, _gps, _bat = build_messages(sample)
    hsq = build_hil_state_quaternion(sample)
    q, rates = ap.estimator.attitude_rates()
    pos, vel = ap.estimator.position_velocity()
    tick = ap.control_tick_state()  # (.., q_sp, rate_sp_in, g, st, alloc, dt, motors)
    t = [sim.time_us]

    def update() -> None:
        t[0] += 4000
        ap.update(t[0], hs, None, hsq, None)

    out = {
        "physics 4 x 1 kHz steps": _per_call_us(lambda: sim.step(4), n),
        "sim.sample_sensors (incl. truth())": _per_call_us(sim.sample_sensors, n),
        "  of which sim.truth() snapshot": _per_call_us(sim.truth, n),
        "build_messages (HIL_SENSOR/GPS/BATTERY)": _per_call_us(lambda: build_messages(sample), n),
        "build_hil_state_quaternion": _per_call_us(lambda: build_hil_state_quaternion(sample), n),
        "Autopilot.update (mean, 50 Hz part amortized)": _per_call_us(update, n),
        "  of which compiled inner loop call": _per_call_us(
            lambda: C.inner_loop(q, rates, tick[7], tick[3], tick[4], tick[8], False, *tick[9:14]), n
        ),
        "  of which compiled position control (per 50 Hz call)": _per_call_us(
            lambda: C.position_control(pos, vel, *ap.position_control_state()), n
        ),
        "sim.set_actuators": _per_call_us(lambda: sim.set_actuators(be._last.controls, True), n),
    }
    t0 = time.perf_counter()
    steps = 5000
    sched.run_until(sim.time_us + steps * 4000)
    out["whole 250 Hz step in the scheduler"] = (time.perf_counter() - t0) / steps * 1e6
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="endurance flights to time")
    parser.add_argument("--parts-only", action="store_true", help="only the per-part breakdown")
    parser.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default=None,
        help="[autopilot] estimator (absent: the scenario's)"
    )
    args = parser.parse_args()
    print(machine_line())
    p = parts()
    whole = p["whole 250 Hz step in the scheduler"]
    print("per-part cost of one 250 Hz control step (µs, measured in isolation):")
    for name, us in p.items():
        print(f"  {name:<58} {us:7.2f} µs  ({100 * us / whole:5.1f} % of the whole step)")
    budget = 4000.0 / TARGET_RTF
    print(
        f"  budget at {TARGET_RTF:.0f}x real time: {budget:.1f} µs per step; now {whole:.1f} µs "
        f"-> {4000.0 / whole:.0f}x; physics alone {4000.0 / p['physics 4 x 1 kHz steps']:.0f}x"
    )
    if args.parts_only:
        return 0
    for k in range(args.repeat):
        load = os.getloadavg()[0]
        cpu0 = time.process_time()
        scenario = load_scenario("endurance")
        if args.estimator is not None:
            scenario.autopilot["estimator"] = args.estimator
        res = run_endurance(scenario)
        cpu = time.process_time() - cpu0
        rtf = res.sim_time_s / res.wall_s
        print(
            f"run {k + 1}: {res.sim_time_s:.1f} s simulated in {res.wall_s:.2f} s wall -> "
            f"real-time factor {rtf:.0f}x (target {TARGET_RTF:.0f}x); CPU {cpu:.2f} s -> "
            f"{res.sim_time_s / cpu:.0f}x per CPU second; load average {load:.2f}"
        )
        if k == 0:
            print(format_report(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
