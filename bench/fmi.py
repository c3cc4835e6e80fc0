"""Cost per step of FMI against the built-in kernel: an imported battery FMU, the exported FMU.

Same vehicle everywhere: iris, fidelity 3 (PM DC motors, Shepherd pack, no converter), 1 kHz,
on the ground at home with the motors commanded to 0.6 (it climbs), for ``--sim-seconds``.

- built-in kernel: ``Simulation.step`` in chunks of 1000 steps and one step per call (the floor of
  any per-step coupling from Python);
- imported battery FMU: the same pack as an FMU (examples/fmi/ShepherdPack.py, pythonfmu, run by
  FMPy) through ``[powertrain] battery_fmu``, coupled every physics step and every 10 ms;
- exported FMU under FMPy: ``sitl fmu export`` of the vehicle, driven through FMPy's FMI 2.0 calls
  (setReal of the 4 throttles, doStep, getReal of the 25 outputs) at 1 ms and 10 ms communication
  steps, and ``fmpy.simulate_fmu`` at a 10 ms output interval.

Times are this process's CPU time (``time.process_time``: the FMUs run in it too), so that a
shared, loaded machine does not inflate them; the ratios are what to quote.

    python bench/fmi.py [--sim-seconds 20]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from bench.machine import machine_line  # noqa: E402
from sitl.scenario import scenario_from_dict  # noqa: E402
from sitl.simulation import Simulation  # noqa: E402
from vehicle.airframe import load_airframe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
THROTTLE = 0.6


def vehicle_doc(**powertrain: object) -> dict:
    return {
        "scenario": {"name": "bench_fmi", "airframe": "iris", "fidelity": 3},
        "powertrain": {"battery": "shepherd", **powertrain},
        "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
        "input": {"mode": "none", "armed": True},
    }


def pack_fields(fmu: Path, step_s: float | None) -> dict:
    b = load_airframe("iris").battery
    fields = {
        "battery_fmu": str(fmu),
        "battery_fmu_resistance_ohm": b.shepherd_resistance_ohm,
        "battery_fmu_start": {
            "cells": float(b.cells_series),
            "capacity": b.capacity_c,
            "cell_max_voltage": b.cell_max_voltage_v,
            "polarization": b.polarization_v,
            "resistance": b.shepherd_resistance_ohm,
            "initial_soc": 1.0,
        },
    }
    if step_s is not None:
        fields["battery_fmu_step_s"] = step_s
    return fields


def time_simulation(doc: dict, steps: int, chunk: int) -> tuple[float, float]:
    """(µs per physics step, final altitude [m]) of ``steps`` steps in calls of ``chunk``."""
    sim = Simulation(scenario_from_dict(doc))
    sim.set_actuators([THROTTLE] * 4, True)
    sim.step(1)  # compile / load the cached kernel, outside the timing
    t0 = time.process_time()
    for _ in range(steps // chunk):
        sim.step(chunk)
    wall = time.process_time() - t0
    return wall / (steps // chunk * chunk) * 1e6, -float(sim.x[2])


def time_exported(fmu_path: Path, sim_seconds: float, step_s: float) -> tuple[float, float]:
    """(µs per communication step, final altitude [m]) of the exported FMU driven through FMPy."""
    from fmpy import extract, instantiate_fmu, read_model_description

    md = read_model_description(str(fmu_path))
    ref = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    throttles = [ref[f"throttle_{k}"] for k in range(4)]
    unzipped = extract(str(fmu_path))
    fmu = instantiate_fmu(unzipped, md)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = round(sim_seconds / step_s)
    t0 = time.process_time()
    for i in range(n):
        fmu.setReal(throttles, [THROTTLE] * 4)
        fmu.doStep(currentCommunicationPoint=i * step_s, communicationStepSize=step_s)
        values = fmu.getReal(outputs)
    wall = time.process_time() - t0
    altitude = values[outputs.index(ref["altitude"])]
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return wall / n * 1e6, altitude


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    args = parser.parse_args()
    import fmpy
    import pythonfmu
    from pythonfmu import FmuBuilder

    from bridges.fmi.export import export_fmu

    print(machine_line())
    print(
        f"fmpy {fmpy.__version__}, pythonfmu {pythonfmu.__version__}; iris fidelity 3, 1 kHz, "
        f"{args.sim_seconds:g} s"
    )
    steps = round(args.sim_seconds * 1000)
    base = 0.0
    for chunk, label in ((1000, "1000 steps per call"), (1, "1 step per call")):
        cost, alt = time_simulation(vehicle_doc(), steps, chunk)
        base = base or cost
        print(
            f"built-in kernel, {label:<20} {cost:8.2f} us/step ({1e6 / cost:9,.0f} steps/s)  alt {alt:.2f} m"
        )
    with tempfile.TemporaryDirectory(prefix="bench_fmi_") as tmp:
        tmp = Path(tmp)
        pack = Path(
            FmuBuilder.build_FMU(ROOT / "examples" / "fmi" / "ShepherdPack.py", dest=tmp / "pack.fmu")
        )
        sys.modules.pop("ShepherdPack", None)
        for step_s, label in ((None, "every step"), (0.01, "every 10 ms")):
            cost, alt = time_simulation(vehicle_doc(**pack_fields(pack, step_s)), steps, 1000)
            print(
                f"battery FMU coupled {label:<17} {cost:8.2f} us/step ({1e6 / cost:9,.0f} steps/s)  "
                f"alt {alt:.2f} m  {cost / base:.0f}x the built-in kernel"
            )
        vehicle = export_fmu(scenario_from_dict(vehicle_doc()), tmp / "vehicle.fmu")
        for step_s in (0.001, 0.01):
            cost, alt = time_exported(vehicle, args.sim_seconds, step_s)
            per_step = cost / round(step_s * 1000)
            print(
                f"exported FMU, FMPy, {step_s * 1000:g} ms comm. step {cost:8.2f} us/comm. step = "
                f"{per_step:.2f} us/physics step  alt {alt:.2f} m  {per_step / base:.0f}x the built-in kernel"
            )
        io = [f"throttle_{k}" for k in range(4)] + ["wind_north", "wind_east", "wind_down", "payload_mass"]
        row = (THROTTLE,) * 4 + (0.0,) * 4
        signal = np.array(
            [(0.0, *row), (args.sim_seconds, *row)],
            dtype=[("time", np.float64)] + [(n, np.float64) for n in io],
        )
        t0 = time.perf_counter()
        result = fmpy.simulate_fmu(
            str(vehicle), stop_time=args.sim_seconds, output_interval=0.01, input=signal
        )
        wall = time.perf_counter() - t0
        print(
            f"fmpy.simulate_fmu, 10 ms output {wall:.3f} s CPU for {args.sim_seconds:g} s sim: "
            f"real-time factor {args.sim_seconds / wall:.0f}x, start-up included "
            f"({len(result)} rows, alt {result['altitude'][-1]:.2f} m)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
