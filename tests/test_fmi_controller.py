"""A controller FMU in place of the embedded autopilot (``[controller] fmu``), run by FMPy.

The FMU is a small sensor-only altitude hold (tests/fmu_models/AltitudeHold.py) built with
pythonfmu; the same class is also run in-process as a backend. Would catch: sensor quantities
mapped to the wrong FMU inputs or in the wrong units, throttles applied in the wrong motor order
or a tick late, FMI timing that differs from the backend's tick, and a mapping that is not
refused at load in one line.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmi_util import MODELS, build_fmu, write_scenario

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from sitl.messages import HilActuatorControls, build_hil_sensor  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
INPUTS = {"gyro_x": "xgyro", "gyro_y": "ygyro", "gyro_z": "zgyro", "baro_alt": "pressure_alt"}
OUTPUTS = {
    "throttle_fr": "throttle_0",
    "throttle_rl": "throttle_1",
    "throttle_fl": "throttle_2",
    "throttle_rr": "throttle_3",
}


@pytest.fixture(scope="module")
def controller(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fmi_controller")
    return tmp, build_fmu("AltitudeHold", tmp / "hold.fmu")


def _doc(log: Path | None, fmu: str | None, **controller) -> dict:
    doc = {
        "scenario": {"name": "ctrl", "airframe": "iris", "fidelity": 4, "duration_s": 8.0, "seed": 3},
        "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
        "input": {"mode": "none", "armed": False},
    }
    if fmu is not None:
        doc["controller"] = {"fmu": fmu, "inputs": dict(INPUTS), "outputs": dict(OUTPUTS), **controller}
    if log is not None:
        doc["log"] = {"rate_hz": 50.0, "path": str(log)}
    return doc


class InProcess:
    """The same controller class, called directly (no FMI): the reference for the FMU run."""

    rate_hz = 250

    def __init__(self) -> None:
        sys.path.insert(0, str(MODELS))
        try:
            from AltitudeHold import AltitudeHold
        finally:
            sys.path.remove(str(MODELS))
            sys.modules.pop("AltitudeHold", None)
        self.model = AltitudeHold(instance_name="inprocess", resources=str(MODELS))
        self.last = None
        self.ticks = 0

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def reset(self) -> None: ...

    def on_tick(self, time_us: int, sim) -> None:
        hil = build_hil_sensor(sim.sample_sensors())
        for name, field in INPUTS.items():
            setattr(self.model, name, float(getattr(hil, field)))
        self.model.do_step(self.ticks / self.rate_hz, 1.0 / self.rate_hz)
        self.ticks += 1
        u = [getattr(self.model, n) for n in OUTPUTS]
        self.last = HilActuatorControls(time_us, u + [0.0] * 12, 128, 0)

    def actuator_command(self):
        return self.last


def _log(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k not in ("mode",)}


def test_the_controller_fmu_flies_like_the_same_controller_in_process(controller):
    tmp, fmu = controller
    run_scenario(load_scenario(write_scenario(tmp / "f.toml", _doc(tmp / "f.csv", fmu.name))), progress=False)
    reference = load_scenario(write_scenario(tmp / "r.toml", _doc(tmp / "r.csv", None)))
    run_scenario(reference, progress=False, backend=InProcess())
    f, r = _log(tmp / "f.csv"), _log(tmp / "r.csv")
    for col in (
        "z_m",
        "x_m",
        "qx",
        "qy",
        "qz",
        "throttle_0",
        "throttle_3",
        "rotor_speed_2_rad_s",
        "bus_voltage_v",
    ):
        assert np.max(np.abs(f[col] - r[col])) <= 1e-9, col
    # it flies: climbs off the ground and holds near the FMU's 3 m target, level
    assert 2.0 < -f["z_m"][-1] < 4.0
    assert np.max(np.abs(f["qx"])) < 0.05 and np.max(np.abs(f["qy"])) < 0.05
    assert np.ptp(f["throttle_0"] - f["throttle_1"]) > 0  # the rate damping acts per motor


def test_parameters_reach_the_controller_fmu(controller):
    tmp, fmu = controller
    doc = _doc(None, fmu.name, start={"target_altitude": 1.5})
    result = run_scenario(load_scenario(write_scenario(tmp / "p.toml", doc)), progress=False)
    assert 1.0 < result.summary["final_altitude_m"] < 2.0


@pytest.mark.parametrize(
    ("controller_fields", "expected"),
    [
        (
            {"inputs": {**INPUTS, "gyro_x": "xgyr"}},
            "controller.inputs.gyro_x = 'xgyr' is not a HIL_SENSOR quantity",
        ),
        ({"inputs": {**INPUTS, "baro_alt": "abs_pressure"}}, "has unit 'm' in hold.fmu, expected 'hPa'"),
        (
            {"outputs": {**OUTPUTS, "throttle_rl": "throttle_0"}},
            "each of throttle_0, throttle_1, throttle_2, throttle_3",
        ),
        (
            {
                "outputs": {
                    "throttle_fr": "throttle_0",
                    "throttle_rl": "throttle_1",
                    "throttle_fl": "throttle_2",
                    "kp": "throttle_3",
                }
            },
            "'kp' is an parameter of hold.fmu, expected an output",
        ),
    ],
    ids=["quantity", "unit", "throttles", "causality"],
)
def test_a_wrong_controller_mapping_is_one_line_at_load_exit_2(controller, controller_fields, expected):
    tmp, fmu = controller
    doc = _doc(None, fmu.name)
    doc["controller"].update(controller_fields)
    scenario = write_scenario(tmp / f"bad_{abs(hash(expected))}.toml", doc)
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


def test_a_controller_fmu_and_the_embedded_autopilot_are_not_both_flying(controller):
    tmp, fmu = controller
    from sitl.scenario import ScenarioError

    doc = _doc(None, fmu.name)
    doc["autopilot"] = {"takeoff_s": 1.0}
    with pytest.raises(
        ScenarioError, match=r"controller.fmu = \"hold.fmu\" and an \[autopilot\] table both fly"
    ):
        load_scenario(write_scenario(tmp / "both.toml", doc))
    doc["autopilot"]["enabled"] = False
    assert load_scenario(write_scenario(tmp / "both.toml", doc)).controller.fmu == "hold.fmu"
