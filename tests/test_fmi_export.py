"""The exported vehicle FMU, checked by FMPy: valid, the same numbers as ``sitl run``, instances.

Would catch: a modelDescription FMPy rejects (missing units, initial unknowns); units that drift
from the kernel's layout tables; an FMU whose kernel, input timing, wind or payload handling differs
from ``sitl run`` of the same throttle schedule; instances that share state; a reset that does not
start over; a communication step that is not a whole number of physics steps accepted silently.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmi_util import fmu_instances, write_scenario

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

pytest.importorskip("pythonfmu")

from bridges.fmi.export import export_fmu, vehicle_scenario  # noqa: E402
from bridges.fmi.variables import OUTPUTS, layout_unit  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

WIND = (1.5, -0.5, 0.2)
PAYLOAD_KG = 0.3
# throttle steps on the open-loop input's 10 ms grid (sitl run applies a schedule at 100 Hz)
SCHEDULE = (
    (0.0, (0.62, 0.62, 0.62, 0.62)),
    (0.8, (0.60, 0.58, 0.58, 0.60)),  # roll/pitch/yaw mix: every output moves
    (1.5, (0.55, 0.57, 0.56, 0.58)),
    (2.2, (0.45, 0.45, 0.45, 0.45)),
)
DURATION_S = 3.0
OUTPUT_COLUMNS = {  # FMU output -> sitl run --log column
    "position_north": "x_m",
    "position_east": "y_m",
    "position_down": "z_m",
    "velocity_north": "vx_m_s",
    "velocity_east": "vy_m_s",
    "velocity_down": "vz_m_s",
    "quaternion_w": "qw",
    "quaternion_x": "qx",
    "quaternion_y": "qy",
    "quaternion_z": "qz",
    "body_rate_x": "p_rad_s",
    "body_rate_y": "q_rad_s",
    "body_rate_z": "r_rad_s",
    "bus_voltage": "bus_voltage_v",
    "battery_current": "battery_current_a",
    "state_of_charge": "battery_soc",
    **{f"motor_current_{k}": f"motor_current_{k}_a" for k in range(4)},
    **{f"motor_speed_{k}": f"rotor_speed_{k}_rad_s" for k in range(4)},
}


def _scenario_doc(log_path: Path) -> dict:
    return {
        "scenario": {"name": "fmi_schedule", "airframe": "iris", "fidelity": 4, "duration_s": DURATION_S},
        "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
        "wind": {"velocity_ned_m_s": list(WIND)},
        "payload": {"mass_kg": PAYLOAD_KG, "attach_s": 0.0},
        "input": {
            "mode": "schedule",
            "armed": True,
            "schedule": [{"t_s": t, "throttle": list(u)} for t, u in SCHEDULE],
        },
        "log": {"rate_hz": 100.0, "path": str(log_path)},
    }


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(scenario path, FMU path, log path) of the schedule scenario and its exported vehicle."""
    tmp = tmp_path_factory.mktemp("fmi_export")
    log = tmp / "run.csv"
    scenario = write_scenario(tmp / "schedule.toml", _scenario_doc(log))
    fmu = export_fmu(vehicle_scenario(scenario), tmp / "vehicle.fmu")
    return scenario, fmu, log


def test_fmpy_validation_finds_nothing_and_units_come_from_the_layout(exported):
    _, fmu, _ = exported
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
    assert [n for n in inputs if n.startswith("throttle")] == [f"throttle_{k}" for k in range(4)]
    assert {"wind_north", "wind_east", "wind_down", "payload_mass"} <= set(inputs)
    assert {"initial_soc", "ambient_temperature", "seed"} <= {
        v.name for v in md.modelVariables if v.causality == "parameter"
    }
    # units as the kernel's layout declares them (read independently of the FMU's own table)
    assert by_name["bus_voltage"].unit == layout_unit("aux", "bus_voltage") == "V"
    assert by_name["motor_speed_2"].unit == "rad/s" and by_name["position_down"].unit == "m"
    assert by_name["throttle_0"].unit == "1" and by_name["payload_mass"].unit == "kg"
    for v in OUTPUTS:
        assert by_name[v.name].causality == "output" and by_name[v.name].description
    xml = ElementTree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    declared = {u.get("name") for u in xml.iter("Unit")}
    assert {v.unit for v in md.modelVariables if v.unit} <= declared


def _input_signal() -> np.ndarray:
    """The schedule as an FMPy input table: steps are two rows at the same time."""
    names = [f"throttle_{k}" for k in range(4)] + ["wind_north", "wind_east", "wind_down", "payload_mass"]
    rows = []
    for i, (t, u) in enumerate(SCHEDULE):
        if i:
            rows.append((t, *SCHEDULE[i - 1][1], *WIND, PAYLOAD_KG))
        rows.append((t, *u, *WIND, PAYLOAD_KG))
    rows.append((DURATION_S, *SCHEDULE[-1][1], *WIND, PAYLOAD_KG))
    return np.array(rows, dtype=[("time", np.float64)] + [(n, np.float64) for n in names])


def test_simulate_fmu_reproduces_sitl_run_of_the_same_schedule(exported):
    scenario, fmu, log = exported
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "sitl", "run", str(scenario)],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stderr
    with log.open() as f:
        rows = list(csv.DictReader(f))
    run = {name: np.array([float(r[name]) for r in rows]) for name in rows[0]}

    result = fmpy.simulate_fmu(
        str(fmu),
        stop_time=DURATION_S,
        output_interval=0.01,
        input=_input_signal(),
        output=[*OUTPUT_COLUMNS, "altitude"],
    )
    t_run = np.round(run["time_s"] * 1e6).astype(np.int64)
    t_fmu = np.round(result["time"] * 1e6).astype(np.int64)
    common, i_run, i_fmu = np.intersect1d(t_run, t_fmu, return_indices=True)
    assert len(common) >= 290  # every 10 ms of the 3 s
    assert -run["z_m"][i_run].min() > 0.5  # it flew: the comparison is not of a vehicle at rest
    for out, col in OUTPUT_COLUMNS.items():
        diff = np.max(np.abs(result[out][i_fmu] - run[col][i_run]))
        assert diff <= 1e-9, f"{out} differs from sitl run's {col} by {diff:g}"
    assert np.allclose(result["altitude"][i_fmu], -run["z_m"][i_run], rtol=0, atol=1e-9)


def test_two_instances_in_one_process_reset_and_terminate(exported):
    _, fmu, _ = exported

    def fly(inst, throttle: float, steps: int = 50) -> list[float]:
        inst.set(**{f"throttle_{k}": throttle for k in range(4)})
        for i in range(steps):
            inst.fmu.doStep(currentCommunicationPoint=i * 0.02, communicationStepSize=0.02)
        return inst.get("altitude", "bus_voltage", "state_of_charge", "motor_speed_0")

    with fmu_instances(fmu, 1) as (alone,):
        alone.initialize()
        reference = fly(alone, 0.6)
    with fmu_instances(fmu, 2) as (a, b):
        a.initialize()
        b.initialize(initial_soc=0.5)
        for i in range(50):  # interleaved: any shared state would show
            for inst, u in ((a, 0.6), (b, 0.3)):
                inst.set(**{f"throttle_{k}": u for k in range(4)})
                inst.fmu.doStep(currentCommunicationPoint=i * 0.02, communicationStepSize=0.02)
        assert a.get("altitude", "bus_voltage", "state_of_charge", "motor_speed_0") == reference
        soc_b = b.get("state_of_charge")[0]
        assert 0.49 < soc_b < 0.5 and b.get("altitude")[0] < reference[0]

        a.fmu.reset()  # back to the state after instantiation: parameters, inputs, clock
        a.initialize()
        assert a.get("altitude", "throttle_0")[0] == 0.0
        assert fly(a, 0.6) == reference
        a.fmu.terminate()
        b.fmu.terminate()


def test_a_step_that_is_not_a_multiple_of_the_physics_step_is_refused(exported):
    _, fmu, _ = exported
    messages = []

    def logger(_component, _instance, status, _category, message):
        messages.append((status, message.decode()))

    with pytest.raises(Exception, match="fmi2DoStep failed"):
        fmpy.simulate_fmu(str(fmu), stop_time=0.01, output_interval=0.0015, logger=logger, debug_logging=True)
    assert any(
        "not a positive multiple of the physics step 0.001 s" in text
        for status, text in messages
        if status == 3
    ), messages


def test_sitl_fmu_export_command(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "paper.fmu"
    cmd = [sys.executable, "-m", "sitl", "fmu", "export", "--airframe", "paper", "--fidelity", "2"]
    done = subprocess.run([*cmd, "--out", str(out)], env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert validate_fmu(str(out)) == []
    carried = zipfile.ZipFile(out).read("resources/vehicle.toml").decode()
    assert "fidelity = 2" in carried and 'airframe = "airframe.toml"' in carried
    assert "paper" in zipfile.ZipFile(out).read("resources/airframe.toml").decode().lower()

    bad = subprocess.run(
        [*cmd[:-1], "7", "--out", str(tmp_path / "x.fmu")], env=env, capture_output=True, text=True
    )
    assert bad.returncode == 2 and not (tmp_path / "x.fmu").exists()
    assert bad.stderr.strip().count("\n") == 0 and "scenario.fidelity = 7" in bad.stderr
