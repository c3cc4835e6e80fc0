"""Sweep throughput: cases per second on 1 and 2 Dask workers, and the batch path's vehicle-steps/s.

1. The same sweep (``--cases`` endurance flights of ``--sim-seconds`` each, payload varied) runs on a
   local Dask cluster of 1 worker and then of 2 (fresh output folders, so nothing is skipped).
   Cluster start-up and the workers' warm-up (kernel load) are timed apart; cases/s counts from the
   first case submitted to the last row written. Efficiency = rate(2) / (2 x rate(1)) on the wall
   clock; on a shared machine (another process on the cores) it also prints each case's CPU time and
   the share of the workers' time spent in cases, and the rate that gives with a free core each.
2. The batch path (``sitl.sweep.batch.VehicleBatch`` -> ``vehicle.kernel.step_batch``): ``--vehicles``
   hovering vehicles stepped together in one compiled call, against the same vehicles stepped one
   ``Simulation.step`` call each. Vehicle-steps per CPU second of this process (one core).

The machine may be shared: the figures are ratios measured in one sitting; the load average is printed.

    python bench/sweep.py [--cases 8] [--sim-seconds 60] [--vehicles 64] [--steps 2000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402


def sweep_rate(n_cases: int, sim_seconds: float, workers: int, folder: Path) -> dict[str, float]:
    """Run the bench sweep on ``workers`` local workers; cases/s after warm-up and the start-up cost."""
    from distributed import as_completed

    from sitl.sweep.cases import build_cases, case_files, load_sweep
    from sitl.sweep.run import run_case, start_client, warm_up
    from sitl.sweep.store import SweepStore

    path = folder / f"bench_{workers}.toml"
    masses = ", ".join(f"{0.05 * k:.2f}" for k in range(n_cases))
    path.write_text(
        f'[sweep]\nscenario = "endurance"\nout = "out_{workers}"\n'
        f'[set]\n"scenario.duration_s" = {sim_seconds}\n[vary]\n"payload.mass_kg" = [{masses}]\n',
        encoding="utf-8",
    )
    spec = load_sweep(path)
    cases = build_cases(spec)
    t0 = time.perf_counter()
    client, n = start_client(None, workers)
    try:
        t1 = time.perf_counter()
        client.run(warm_up)
        files = client.scatter(case_files(spec), broadcast=True)
        t2 = time.perf_counter()
        futures = [client.submit(run_case, files, c.index, c.id, c.values, pure=False) for c in cases]
        store = SweepStore(spec.out_dir)
        walls, cpus = [], []
        for fut in as_completed(futures):
            row = fut.result()
            if row["status"] != "ok":
                raise RuntimeError(f"bench case failed: {row['error']}")
            walls.append(row["wall_s"])
            cpus.append(row["cpu_s"])
            store.append(row)
        t3 = time.perf_counter()
        store.close()
    finally:
        client.close()
        client.cluster.close()
    return {
        "workers": n,
        "cluster_s": t1 - t0,
        "warm_s": t2 - t1,
        "run_s": t3 - t2,
        "cases_per_s": len(cases) / (t3 - t2),
        "case_wall_s": sum(walls) / len(walls),
        "case_cpu_s": sum(cpus) / len(cpus),
        # the share of the workers' time spent inside cases (the rest: scheduling, transfer, idle)
        "busy": sum(walls) / (n * (t3 - t2)),
    }


def batch_rates(n_vehicles: int, steps: int) -> dict[str, float]:
    """Vehicle-steps per CPU second: the batch path against one Simulation.step call per vehicle."""
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation
    from sitl.sweep.batch import VehicleBatch

    def fleet() -> list[Simulation]:
        sims = []
        for k in range(n_vehicles):
            sim = Simulation(load_scenario("hover", {"payload.mass_kg": 0.01 * (k % 40)}))
            sim.set_payload(True)
            sim.set_actuators([sim.hover().throttle] * 4, True)
            sims.append(sim)
        return sims

    out = {}
    for chunk in (steps, 4):  # all steps in one call; 4 steps a call (one 250 Hz control tick)
        alone = fleet()
        for s in alone:
            s.step(2)  # compiled / loaded outside the timing
        t0 = time.process_time()
        for _ in range(steps // chunk):
            for s in alone:
                s.step(chunk)
        out[f"single_{chunk}"] = n_vehicles * (steps // chunk) * chunk / (time.process_time() - t0)
        batch = VehicleBatch(fleet())
        batch.step(2)
        t0 = time.process_time()
        for _ in range(steps // chunk):
            batch.step(chunk)
        out[f"batch_{chunk}"] = n_vehicles * (steps // chunk) * chunk / (time.process_time() - t0)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--sim-seconds", type=float, default=60.0, help="simulated seconds per case")
    parser.add_argument("--vehicles", type=int, default=64)
    parser.add_argument("--steps", type=int, default=2000, help="physics steps per vehicle (batch bench)")
    parser.add_argument("--no-dask", action="store_true", help="only the batch path")
    args = parser.parse_args()
    print(machine_line() + f"; load average {os.getloadavg()[0]:.2f}")
    b = batch_rates(args.vehicles, args.steps)
    for chunk in (args.steps, 4):
        print(
            f"batch path    {args.vehicles} vehicles, {chunk} steps per call: one step_batch call for all: "
            f"{b[f'batch_{chunk}']:,.0f} vehicle-steps/s per core; one Simulation.step per vehicle: "
            f"{b[f'single_{chunk}']:,.0f} ({b[f'batch_{chunk}'] / b[f'single_{chunk}']:.2f}x)"
        )
    if not args.no_dask:
        with tempfile.TemporaryDirectory(prefix="sitl-bench-sweep-") as tmp:
            r1 = sweep_rate(args.cases, args.sim_seconds, 1, Path(tmp))
            r2 = sweep_rate(args.cases, args.sim_seconds, 2, Path(tmp))
        for r in (r1, r2):
            print(
                f"dask          {r['workers']} worker(s): {args.cases} cases of {args.sim_seconds:.0f} s in "
                f"{r['run_s']:.1f} s -> {r['cases_per_s']:.3f} cases/s (mean case "
                f"{r['case_wall_s']:.2f} s wall, {r['case_cpu_s']:.2f} s CPU; workers busy {r['busy']:.0%}); "
                f"cluster start {r['cluster_s']:.1f} s, warm-up {r['warm_s']:.1f} s"
            )
        eff = r2["cases_per_s"] / (2.0 * r1["cases_per_s"])
        speedup = r2["cases_per_s"] / r1["cases_per_s"]
        print(f"scaling       2 workers / 1 worker = {speedup:.2f}x, efficiency {eff:.0%} (wall clock)")
        # with a free core per worker a case takes its CPU time: what the cluster then delivers
        free = [r["workers"] * r["busy"] / r["case_cpu_s"] for r in (r1, r2)]
        print(
            f"per CPU       a case costs {r1['case_cpu_s']:.2f} s CPU on 1 worker, "
            f"{r2['case_cpu_s']:.2f} s on 2; "
            f"with a free core per worker: {free[0]:.2f} -> {free[1]:.2f} cases/s, efficiency "
            f"{free[1] / (2 * free[0]):.0%}"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
