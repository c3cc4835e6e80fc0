"""Every value from outside is checked when the scenario is loaded, on every command and path.

The scenario's tables (``[sensors]``, ``[autopilot]``, ``[params]``) and the airframe it names are
checked by ``sitl.scenario.load_scenario`` with the rows of ``common.schema`` (nothing waits for the
vehicle to be built); each error names the field, the value and what is allowed. Impossible
physics (negative load power, a cut-off above the full cell, a falling OCV table, two rotors at one
place) is refused like an out-of-range number. Through the CLI every such error is one line on
stderr, exit 2, no traceback, served or headless.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.scenario import ScenarioError, load_scenario
from vehicle.airframe import bundled_airframe_path

ROOT = Path(__file__).resolve().parent.parent
IRIS = bundled_airframe_path("iris").read_text()


def _errors(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return info.value.errors


@pytest.fixture
def scenario(tmp_path: Path):
    """Write ``case.toml`` (airframe ``frame.toml`` beside it, iris with ``edit`` applied)."""

    def _write(body: str = "", edit=lambda text: text) -> Path:
        (tmp_path / "frame.toml").write_text(edit(IRIS))
        path = tmp_path / "case.toml"
        path.write_text('[scenario]\nairframe = "frame.toml"\nduration_s = 0.1\n' + body)
        return path

    return _write


def _sitl(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "sitl", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


# ---------------------------------------------------------------- scenario tables


def test_unknown_sensors_key_rejected_at_load(scenario):
    (err,) = _errors(scenario("[sensors]\nimu_rate = 250\n"))
    assert "unknown field 'sensors.imu_rate'" in err and "imu_rate_hz" in err


def test_sensors_value_out_of_range_names_the_range(scenario):
    errs = _errors(scenario("[sensors]\nimu_rate_hz = 0\nbaro_noise_pa = -1.0\n"))
    assert any(
        "sensors.imu_rate_hz = 0 is out of range (allowed 1 <= value <= 1000000 Hz)" in e for e in errs
    )
    assert any("sensors.baro_noise_pa = -1.0 is out of range (allowed value >= 0 Pa)" in e for e in errs)


def test_unknown_autopilot_key_rejected_at_load(scenario):
    (err,) = _errors(scenario("[autopilot]\ntakeof_s = 1.0\n"))
    assert "unknown field 'autopilot.takeof_s'" in err and "takeoff_s" in err


def test_huge_takeoff_time_and_nan_waypoint_refused(scenario):
    errs = _errors(
        scenario("[autopilot]\ntakeoff_s = 1e308\nmission = [[nan, 0.0, 5.0], [1.0, 2.0, -3.0]]\n")
    )
    assert any(
        "autopilot.takeoff_s = 1e+308 is out of range (allowed 0 <= value <= 86400 s)" in e for e in errs
    )
    assert any(
        "autopilot.mission[0][0] = nan is out of range (allowed -10000 <= value <= 10000 m)" in e
        for e in errs
    )
    assert any(
        "autopilot.mission[1][2] = -3.0 is out of range (allowed 0 < value <= 500 m" in e for e in errs
    )


def test_takeoff_altitude_with_a_mission_must_fit_mis_takeoff_alt(scenario):
    (err,) = _errors(scenario("[autopilot]\ntakeoff_s = 1\ntakeoff_alt_m = 100.0\nmission = [[1, 2, 3]]\n"))
    assert "autopilot.takeoff_alt_m = 100.0 is out of range with a mission (allowed 0 <= value <= 80 m" in err


def test_params_checked_at_load_with_their_ranges(scenario):
    errs = _errors(scenario("[params]\nMIS_TAKEOFF_ALT = -5\nMPC_XY_CRUSE = 3.0\nCOM_LOW_BAT_ACT = 1.5\n"))
    assert any("params.MIS_TAKEOFF_ALT = -5 is out of range (allowed 0 <= value <= 80 m)" in e for e in errs)
    assert any("unknown field 'params.MPC_XY_CRUSE' (did you mean: MPC_XY_CRUISE" in e for e in errs)
    assert any("params.COM_LOW_BAT_ACT = 1.5 is not an integer" in e for e in errs)


# ---------------------------------------------------------------- unreadable files


def test_binary_scenario_file_is_one_line(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\x00\x01\xff\xfe binary")
    (err,) = _errors(path)
    assert err == "bin.toml: cannot read: not UTF-8 text (byte 0xff at offset 2)"


def test_binary_airframe_file_is_one_line(scenario, tmp_path):
    path = scenario()
    (tmp_path / "frame.toml").write_bytes("name = 'é'\n".encode("latin-1"))
    (err,) = _errors(path)
    assert err.startswith("frame.toml: cannot read: not UTF-8 text (byte 0xe9")


# ---------------------------------------------------------------- impossible physics of the airframe


def _sub(old: str, new: str):
    def edit(text: str) -> str:
        assert old in text
        return text.replace(old, new, 1)

    return edit


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "power = { value = 2.5,",
            "power = { value = -2.5,",
            "loads[0].power = -2.5 is out of range (allowed 0 <= value <= 10000 W)",
        ),
        (
            'cell_min_voltage = { value = 3.0, unit = "V"',
            'cell_min_voltage = { value = 4.5, unit = "V"',
            "battery.cell_min_voltage = 4.5 is out of range (allowed value < "
            "battery.cell_max_voltage = 4.2 V",
        ),
        (
            "ocv_cell = { value = [2.499, 2.7552, 2.8896,",
            "ocv_cell = { value = [2.499, 2.8896, 2.7552,",
            "battery.ocv_cell[2] = 2.7552 is out of range (allowed value >= battery.ocv_cell[1] = 2.8896 V",
        ),
        (
            "value = [-0.1515, -0.1875, 0.0]",
            "value = [0.1515, 0.245, 0.0]",
            "rotors[0] and rotors[1] are 0 m apart (allowed >= propeller.diameter = 0.254 m",
        ),
        (
            "value = [0.1515, 0.245, 0.0]",
            "value = [nan, 0.245, 0.0]",
            "rotors[0].position_frd[0] = nan is out of range (allowed -5 <= value <= 5 m)",
        ),
    ],
    ids=["negative-load-power", "cutoff-above-full-cell", "falling-ocv", "rotors-at-one-place", "nan-rotor"],
)
def test_impossible_airframe_refused_at_load(scenario, old, new, message):
    errs = _errors(scenario(edit=_sub(old, new)))
    assert any(e == f"frame.toml: {message}" or e.startswith(f"frame.toml: {message}") for e in errs), errs


# ---------------------------------------------------------------- the command line


@pytest.mark.parametrize("serve", [True, False], ids=["served", "headless"])
def test_bad_params_exit_2_served_and_headless(scenario, tmp_path, serve):
    path = scenario("[autopilot]\ntakeoff_s = 1.0\n[params]\nMIS_TAKEOFF_ALT = -5\n")
    res = _sitl("run", str(path), "--instance", "91", *([] if serve else ["--no-serve"]), cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines == [
        "sitl: case.toml: params.MIS_TAKEOFF_ALT = -5 is out of range (allowed 0 <= value <= 80 m)"
    ]


def test_binary_scenario_exit_2_without_traceback(tmp_path):
    (tmp_path / "bin.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    res = _sitl("run", "bin.toml", "--no-serve", cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert re.fullmatch(
        r"sitl: bin.toml: cannot read: not UTF-8 text \(byte 0x89 at offset 0\)\n", res.stderr
    )


def test_relative_airframe_option_resolves_against_the_working_directory(tmp_path):
    here = tmp_path / "work"
    here.mkdir()
    (here / "mine.toml").write_text(IRIS.replace('value = 1.5, unit = "kg"', 'value = 1.6, unit = "kg"'))
    res = _sitl(
        "run", "hover", "--airframe", "mine.toml", "--no-serve", "--duration", "0.05", "--quiet", cwd=here
    )
    assert res.returncode == 0, res.stderr
    assert str(here / "mine.toml") in res.stdout  # the summary names the airframe it flew


def test_airframe_checked_by_the_same_engine_typo_and_unknown_quantity_key(scenario):
    """A misspelt airframe key is refused (it used to be ignored), and so is a stray quantity key."""
    typo = '[body]\nmas = { value = 2.0, unit = "kg", source = "x" }\n'
    errs = _errors(scenario(edit=_sub("[body]\n", typo)))
    assert errs == ["frame.toml: unknown field 'body.mas' (known: mass, inertia_cm, cm_offset_frd, "
                    "drag_linear_frd, drag_quadratic_frd)"]  # fmt: skip
    errs = _errors(scenario(edit=_sub('spin_inertia = { value = ', 'spin_inertia = { value = "big", x = ')))
    assert any("propeller.spin_inertia: unknown key(s) x" in e for e in errs), errs
