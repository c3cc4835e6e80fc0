"""Cost of the thermal models in the compiled step: the iris kernel with thermal on and off, in one
process, alternated, best of six (the machine is shared: compare ratios, not absolute figures).

    python bench/thermal_cost.py [--steps 50000] [--repeats 6]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402
from sitl.scenario import scenario_from_dict  # noqa: E402
from sitl.simulation import Simulation  # noqa: E402
from vehicle.kernel import step_many  # noqa: E402
from vehicle.layout import P_THERMAL, X_CURRENT, X_ROTOR  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--repeats", type=int, default=6)
    args = ap.parse_args()
    doc = {
        "scenario": {"airframe": "iris", "duration_s": 60.0},
        "initial": {"position_ned_m": [0.0, 0.0, -10.0]},
        "input": {"mode": "hover"},
    }
    sc = scenario_from_dict(doc)
    best = {True: float("inf"), False: float("inf")}
    for _ in range(args.repeats):
        for on in (True, False):
            sim = Simulation(sc)
            sim.p[P_THERMAL] = 1.0 if on else 0.0
            hp = sim.hover()
            sim.x[X_ROTOR : X_ROTOR + 4] = hp.rotor_speed_rad_s
            sim.x[X_CURRENT : X_CURRENT + 4] = hp.motor_current_a
            sim.set_actuators([hp.throttle] * 4, True)
            sim.step(10)  # compiled outside the timed region
            t0 = time.perf_counter()
            step_many(sim.x, sim.aux, sim.p, sim.rot, sim.ocv_soc, sim.ocv_v, 0, 1000, args.steps)
            best[on] = min(best[on], time.perf_counter() - t0)
    print(machine_line())
    for on in (True, False):
        us = best[on] / args.steps * 1e6
        print(f"thermal {'on ' if on else 'off'}: {us:.2f} us/step (best of {args.repeats})")
    print(f"ratio on/off: {best[True] / best[False]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
