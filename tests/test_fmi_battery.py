"""A battery FMU in place of the built-in pack (``[powertrain] battery_fmu``), run by FMPy.

The FMU is the built-in Shepherd pack (the kernel's own functions) built with pythonfmu, so a
flight on it is checked against the flight on the built-in pack. Would catch: a seam that
couples the wrong current or lags the voltage (the R-compensated coupling is exact for this
pack), SoC not taken from the FMU, the autopilot's compiled path bypassing the FMU, and a mapping
with a wrong name, unit or causality that is not refused at load in one line.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmi_util import build_fmu, write_scenario

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402
from vehicle.airframe import load_airframe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SOC0 = 0.8


@pytest.fixture(scope="module")
def packs(tmp_path_factory):
    """(folder, FMU of the Shepherd pack, the same with its current input in mA)."""
    tmp = tmp_path_factory.mktemp("fmi_battery")
    return (
        tmp,
        build_fmu("ShepherdPack", tmp / "pack.fmu"),
        build_fmu("ShepherdPack", tmp / "pack_ma.fmu", current_unit="mA"),
    )


def _pack_start() -> dict[str, float]:
    b = load_airframe("iris").battery
    return {
        "cells": float(b.cells_series),
        "capacity": b.capacity_c,
        "cell_max_voltage": b.cell_max_voltage_v,
        "polarization": b.polarization_v,
        "resistance": b.shepherd_resistance_ohm,
        "initial_soc": SOC0,
    }


def _doc(name: str, log: Path | None, fmu: str | None = None, autopilot: bool = False, **fmu_fields) -> dict:
    doc = {
        "scenario": {"name": name, "airframe": "iris", "fidelity": 3, "duration_s": 4.0},
        # thermal off: the FMU pack has no temperature law, the built-in one would (test_thermal)
        "powertrain": {"battery": "shepherd", "initial_soc": SOC0, "thermal": False},
        "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
        "input": {
            "mode": "schedule",
            "armed": True,
            "schedule": [
                {"t_s": 0.0, "throttle": [0.7] * 4},
                {"t_s": 1.5, "throttle": [0.5, 0.52, 0.5, 0.52]},
            ],
        },
    }
    if autopilot:
        doc["scenario"]["duration_s"] = 12.0
        doc["input"] = {"mode": "none", "armed": False}
        doc["autopilot"] = {"takeoff_s": 1.0, "takeoff_alt_m": 5.0}
    if log is not None:
        doc["log"] = {"rate_hz": 50.0, "path": str(log)}
    if fmu is not None:
        b = load_airframe("iris").battery
        doc["powertrain"].update(
            battery_fmu=fmu,
            battery_fmu_resistance_ohm=b.shepherd_resistance_ohm,
            battery_fmu_start=_pack_start(),
        )
        doc["powertrain"].update(fmu_fields)
    return doc


def _log(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


COMPARED = (
    "z_m",
    "vz_m_s",
    "bus_voltage_v",
    "battery_current_a",
    "rotor_speed_0_rad_s",
    "motor_current_1_a",
    "qx",
)


def test_the_shepherd_pack_as_an_fmu_flies_like_the_builtin_pack(packs):
    tmp, pack, _ = packs
    builtin = run_scenario(
        load_scenario(write_scenario(tmp / "b.toml", _doc("b", tmp / "b.csv"))), progress=False
    )
    imported = run_scenario(
        load_scenario(write_scenario(tmp / "f.toml", _doc("f", tmp / "f.csv", pack.name))), progress=False
    )
    a, b = _log(tmp / "b.csv"), _log(tmp / "f.csv")
    assert a["z_m"].min() < -1.0  # it climbed: the pack was loaded
    for col in COMPARED:
        assert np.max(np.abs(a[col] - b[col])) <= 1e-9 * max(1.0, np.max(np.abs(a[col]))), col
    # the SoC in the summary is the FMU's own output (its coulomb count of the coupled current)
    assert imported.summary["final_soc"] == pytest.approx(builtin.summary["final_soc"], abs=1e-12)
    assert imported.summary["final_soc"] < SOC0 - 1e-4


def test_an_uncompensated_coupling_lags_by_one_step_only(packs):
    tmp, pack, _ = packs
    run_scenario(load_scenario(write_scenario(tmp / "b2.toml", _doc("b2", tmp / "b2.csv"))), progress=False)
    doc = _doc(
        "r0", tmp / "r0.csv", pack.name, battery_fmu_resistance_ohm=0.0
    )  # an ideal source at V(t - dt)
    run_scenario(load_scenario(write_scenario(tmp / "r0.toml", doc)), progress=False)
    coarse = _doc("c", tmp / "c.csv", pack.name, battery_fmu_step_s=0.01)  # 10 ms coupling, R compensated
    run_scenario(load_scenario(write_scenario(tmp / "c.toml", coarse)), progress=False)
    a, lag, slow = _log(tmp / "b2.csv"), _log(tmp / "r0.csv"), _log(tmp / "c.csv")
    for other in (lag, slow):
        assert np.max(np.abs(a["bus_voltage_v"] - other["bus_voltage_v"])) < 0.05  # V, of ~11.5
        assert np.max(np.abs(a["z_m"] - other["z_m"])) < 0.05  # m, of ~3 m climbed
        assert np.max(np.abs(a["bus_voltage_v"] - other["bus_voltage_v"])) > 1e-9  # not the same run


def test_a_headless_autopilot_flight_on_the_battery_fmu(packs):
    tmp, pack, _ = packs
    builtin = run_scenario(
        load_scenario(write_scenario(tmp / "ab.toml", _doc("ab", None, autopilot=True))), progress=False
    )
    scen = load_scenario(write_scenario(tmp / "af.toml", _doc("af", None, pack.name, autopilot=True)))
    imported = run_scenario(scen, progress=False)
    assert imported.summary["max_altitude_m"] > 4.5
    for key in ("final_soc", "max_altitude_m", "min_bus_voltage_v", "energy_battery_j"):
        assert imported.summary[key] == pytest.approx(builtin.summary[key], rel=1e-9), key


@pytest.mark.parametrize(
    ("fields", "fmu", "expected"),
    [
        (
            {"battery_fmu_current": "amps"},
            "pack.fmu",
            "battery_fmu_current = 'amps' names no variable of pack.fmu",
        ),
        ({}, "pack_ma.fmu", "battery_fmu_current = 'current' has unit 'mA' in pack_ma.fmu, expected 'A'"),
        ({"battery_fmu_voltage": "current"}, "pack.fmu", "is an input of pack.fmu, expected an output"),
        ({}, "missing.fmu", "powertrain.battery_fmu = "),
    ],
    ids=["name", "unit", "causality", "file"],
)
def test_a_wrong_mapping_is_one_line_at_load_exit_2(packs, fields, fmu, expected):
    tmp = packs[0]
    scenario = write_scenario(tmp / f"bad_{len(fields)}_{fmu}.toml", _doc("bad", None, fmu, **fields))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "sitl", "run", str(scenario)],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 2, done.stderr
    assert expected in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_mapping_is_checked_when_the_scenario_is_loaded(packs):
    tmp = packs[0]
    from sitl.scenario import ScenarioError

    scenario = write_scenario(tmp / "load.toml", _doc("load", None, "pack_ma.fmu", battery_fmu_soc="charge"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario)  # nothing is built or run: the FMU's description is read at load
    assert info.value.errors == [
        "load.toml: pack_ma.fmu: powertrain.battery_fmu_current = 'current' has unit 'mA' in pack_ma.fmu, "
        "expected 'A'",
        "load.toml: pack_ma.fmu: powertrain.battery_fmu_soc = 'charge' names no variable of pack_ma.fmu "
        "(its outputs: soc, voltage)",
    ]


def test_a_vehicle_on_a_battery_fmu_is_refused_by_the_batch_path(packs):
    tmp, pack, _ = packs
    from sitl.simulation import Simulation
    from sitl.sweep.batch import VehicleBatch

    sims = [Simulation(load_scenario(write_scenario(tmp / "batch.toml", _doc("batch", None, pack.name))))]
    with pytest.raises(ValueError, match="imported battery FMU"):
        VehicleBatch(sims)
