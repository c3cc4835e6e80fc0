"""A user's endurance test of the default quad through the ``sitl`` pytest fixture, end to end.

Writes the test a user would write (the bundled ``endurance`` scenario: take off at 1 s, hold 5 m
until the battery failsafe returns and lands it; the embedded autopilot flies it, no MAVLink client),
runs pytest on it in a fresh process (start-up, numba cache load, the flight, the teardown) and
prints the wall time next to the issue's target (< 10 s). ``--cap S`` is the simulated-time cap
of the run (the scenario's duration; default 1000 s: the failsafe landing comes at ~979 s).

    python bench/fixture_endurance.py [--cap 1000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

TARGET_S = 10.0

USER_TEST = """
import pytest


@pytest.mark.sitl(scenario="endurance", duration={cap}, serve=False, timeout=600)
def test_endurance_lands_on_the_failsafe(sitl):
    result = sitl.result()
    result.assert_requirements(flight_time_min=10.0, min_voltage_v=9.0)
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cap", type=float, default=1000.0, help="simulated-time cap [s] (default 1000)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        test = Path(tmp) / "test_user_endurance.py"
        test.write_text(textwrap.dedent(USER_TEST.format(cap=args.cap)), encoding="utf-8")
        logs = Path(tmp) / "reports"  # not "sitl": `python -m sitl` would import that folder
        cmd = [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            str(test),
            f"--sitl-log-dir={logs}",
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        summaries = list(logs.glob("*/summary.json"))
        s = json.loads(summaries[0].read_text()) if summaries else {}
    verdict = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else "(no pytest output)"
    print("fixture endurance: default quad (iris, fidelity 4), scenario 'endurance', embedded autopilot")
    print(f"pytest            {verdict}")
    if s:
        print(
            f"flight            sim time {s['sim_time_s']:.1f} s (cap {args.cap:g} s), min bus voltage "
            f"{s['min_bus_voltage_v']:.2f} V, final SoC {100 * s['final_soc']:.1f} %, "
            f"max altitude {s['max_altitude_m']:.1f} m, touchdowns {s['touchdowns']}"
        )
        print(
            f"simulator         wall {s['wall_s']:.2f} s in the run loop, real-time factor "
            f"{s['real_time_factor']:.0f}x"
        )
    print(
        f"end to end        {wall:.2f} s wall (pytest start-up + simulator start-up + flight + teardown); "
        f"target < {TARGET_S:g} s: {'MET' if wall < TARGET_S else 'NOT MET'}"
    )
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-2000:], sep="\n", file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
