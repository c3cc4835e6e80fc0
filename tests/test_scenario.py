"""Scenario loading and strict validation (sitl/scenario.py).

Airframe files are written to tmp_path (the bundled airframes belong to another module), so every
test here runs whether or not vehicle/airframes/*.toml exist yet.
"""

from __future__ import annotations

import dataclasses
import shutil
import textwrap
import tomllib
from pathlib import Path

import pytest
import tomli_w

from sitl import scenario as sc
from sitl.scenario import ScenarioError, apply_overrides, list_scenarios, load_scenario, scenario_from_dict
from vehicle.airframe import bundled_airframe_path


@pytest.fixture
def write(tmp_path: Path):
    """Write a scenario file (with an airframe file beside it) and return its path."""
    shutil.copy(bundled_airframe_path("iris"), tmp_path / "frame.toml")

    def _write(body: str, name: str = "case.toml", airframe: str | None = "frame.toml") -> Path:
        head = f'[scenario]\nairframe = "{airframe}"\n' if airframe is not None else "[scenario]\n"
        text = textwrap.dedent(body)
        # a body that starts its own [scenario] table appends to the generated head
        if text.lstrip().startswith("[scenario]"):
            text = text.lstrip()[len("[scenario]") :]
        path = tmp_path / name
        path.write_text(head + text)
        return path

    return _write


def errors_of(path: Path, **kw) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kw)
    return info.value.errors


# ---------------------------------------------------------------- valid files


def test_minimal_file_gets_every_default(write, tmp_path):
    s = load_scenario(write(""))
    assert s.meta == sc.ScenarioMeta(
        name="case",
        description="",
        airframe="frame.toml",
        fidelity=4,
        seed=0,
        duration_s=30.0,
        physics_rate_hz=1000,
    )
    assert s.powertrain == sc.PowertrainChoice(
        motor="dc", battery=None, converter="averaged", initial_soc=1.0
    )
    assert s.clock == sc.ClockConfig(mode="lockstep", speedup=1.0)
    assert s.initial == sc.InitialState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), on_ground=True)
    assert s.payload == sc.PayloadConfig(0.0, (0.0, 0.0, 0.0), "mass", 0.0, None)
    assert s.wind == sc.WindConfig((0.0, 0.0, 0.0), 0.0, 2.0)
    assert s.input == sc.OpenLoopInput(mode="hover", armed=True, schedule=())
    assert s.log == sc.LogConfig(rate_hz=50.0, path=None)
    assert (s.sensors, s.autopilot, s.params) == ({}, {}, {})
    assert s.airframe_path == (tmp_path / "frame.toml").resolve()
    assert s.source_path == tmp_path / "case.toml"
    assert s.physics_dt_us == 1000 and s.duration_us == 30_000_000
    # vectors are tuples of floats even when taken from defaults or written as integers
    assert isinstance(s.initial.position_ned_m, tuple)
    assert type(s.meta.duration_s) is float


def test_full_file_values_and_schedule_in_integer_microseconds(write):
    s = load_scenario(
        write("""
        [scenario]
        name = "full"
        duration_s = 2
        physics_rate_hz = 2000
        [initial]
        position_ned_m = [1, 2, -3]
        [input]
        mode = "schedule"
        [[input.schedule]]
        t_s = 0
        throttle = [0.5, 0.5, 0.5, 0.5]
        [[input.schedule]]
        t_s = 0.1234567
        throttle = [0.6, 0.6, 0.6, 1]
        [sensors]
        accel_noise_m_s2 = 0.1
        [params]
        MPC_XY_P = 0.95
    """)
    )
    assert s.meta.name == "full" and s.meta.duration_s == 2.0 and s.physics_dt_us == 500
    assert s.initial.position_ned_m == (1.0, 2.0, -3.0)
    assert s.initial.on_ground is False  # default follows z != 0
    assert s.input.schedule == ((0, (0.5, 0.5, 0.5, 0.5)), (123457, (0.6, 0.6, 0.6, 1.0)))
    assert s.sensors == {"accel_noise_m_s2": 0.1}
    assert s.params == {"MPC_XY_P": 0.95}


def test_scenario_is_frozen(write):
    s = load_scenario(write(""))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.meta.seed = 3  # type: ignore[misc]


# ---------------------------------------------------------------- each kind of error


def test_unknown_key_lists_the_known_ones(write):
    errs = errors_of(write("[wind]\ngust = 3.0\n"))
    assert errs == [
        "case.toml: unknown field 'wind.gust' (known: velocity_ned_m_s, gust_std_m_s, gust_tau_s)"
    ]


def test_unknown_section(write):
    (err,) = errors_of(write("[winds]\ngust_std_m_s = 3.0\n"))
    assert "unknown field 'winds'" in err and "wind," in err


def test_wrong_type_names_field_value_and_expected_type(write):
    (err,) = errors_of(write('[scenario]\nfidelity = "4"\n'))
    assert err == 'case.toml: scenario.fidelity = "4" has the wrong type (expected an integer, got a string)'


def test_integral_float_is_not_an_integer(write):
    (err,) = errors_of(write("[scenario]\nseed = 1.0\n"))
    assert "scenario.seed = 1.0 has the wrong type (expected an integer" in err


def test_bool_is_not_a_number(write):
    (err,) = errors_of(write("[wind]\ngust_std_m_s = true\n"))
    assert "wind.gust_std_m_s = true has the wrong type (expected a number [m/s], got a boolean)" in err


def test_section_must_be_a_table(write, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text('sensors = 3\n[scenario]\nairframe = "frame.toml"\n')
    (err,) = errors_of(path)
    assert "sensors = 3 has the wrong type (expected a table" in err


def test_out_of_range_message(write):
    errs = errors_of(
        write("[wind]\ngust_std_m_s = -1.0\n"),
    )
    assert errs == ["case.toml: wind.gust_std_m_s = -1.0 is out of range (allowed 0 <= value <= 30 m/s)"]


def test_open_lower_bound(write):
    (err,) = errors_of(write("[scenario]\nduration_s = 0.0\n"))
    assert err == "case.toml: scenario.duration_s = 0.0 is out of range (allowed 0 < value <= 86400 s)"


def test_nan_is_out_of_range(write):
    (err,) = errors_of(write("[payload]\nattach_s = nan\n"))
    assert "payload.attach_s = nan is out of range (allowed value >= 0 s)" in err


def test_bad_choice_lists_the_choices(write):
    (err,) = errors_of(write('[powertrain]\nmotor = "bldc"\n'))
    assert err == (
        'case.toml: powertrain.motor = "bldc" is not an allowed choice '
        '(allowed: "ideal" | "dc" | "dc_locked")'
    )


def test_missing_required_field(write):
    (err,) = errors_of(write("", airframe=None))
    assert err.startswith("case.toml: missing required field 'scenario.airframe'")


def test_schedule_must_strictly_increase_and_error_names_the_index(write):
    errs = errors_of(
        write("""
        [input]
        mode = "schedule"
        [[input.schedule]]
        t_s = 0.0
        throttle = [0.5, 0.5, 0.5, 0.5]
        [[input.schedule]]
        t_s = 1.0
        throttle = [0.5, 0.5, 0.5, 0.5]
        [[input.schedule]]
        t_s = 1.0
        throttle = [0.5, 0.5, 0.5, 0.5]
    """)
    )
    assert errs == [
        "case.toml: input.schedule[2].t_s = 1.0 is not strictly increasing "
        "(allowed value > input.schedule[1].t_s = 1.0 s)"
    ]


def test_schedule_entries_are_validated_with_the_same_schema(write):
    errs = errors_of(
        write("""
        [input]
        mode = "schedule"
        [[input.schedule]]
        t_s = 0.0
        throttle = [0.5, 0.5, 1.5, 0.5]
        [[input.schedule]]
        t_s = 1.0
        throttle = [0.5, 0.5]
        extra = 1
    """)
    )
    assert "case.toml: input.schedule[0].throttle[2] = 1.5 is out of range (allowed 0 <= value <= 1)" in errs
    assert any(
        "input.schedule[1].throttle = [0.5, 0.5] has the wrong type (expected an array of 4 numbers" in e
        for e in errs
    )
    assert "case.toml: unknown field 'input.schedule[1].extra' (known: t_s, throttle)" in errs


def test_schedule_needs_schedule_mode_and_vice_versa(write):
    (err,) = errors_of(write('[input]\nmode = "schedule"\n'))
    assert 'input.mode = "schedule" needs at least one [[input.schedule]]' in err
    (err,) = errors_of(write("[[input.schedule]]\nt_s = 0.0\nthrottle = [0.1, 0.1, 0.1, 0.1]\n"))
    assert 'input.schedule is given but input.mode = "hover"' in err


def test_physics_rate_must_divide_one_second_in_microseconds(write):
    (err,) = errors_of(write("[scenario]\nphysics_rate_hz = 768\n"))
    assert err.startswith("case.toml: scenario.physics_rate_hz = 768 does not divide 1000000 exactly")
    # in range but also checked against its range first
    (err,) = errors_of(write("[scenario]\nphysics_rate_hz = 50\n"))
    assert "scenario.physics_rate_hz = 50 is out of range (allowed 100 <= value <= 10000 Hz)" in err


def test_z_above_zero_is_below_ground(write):
    (err,) = errors_of(write("[initial]\nposition_ned_m = [0.0, 0.0, 1.0]\n"))
    assert err == (
        "case.toml: initial.position_ned_m[2] = 1.0 is out of range "
        "(allowed -10000 <= value <= 0 m; z is down and the ground is at z = 0)"
    )


def test_on_ground_requires_z_zero(write):
    (err,) = errors_of(write("[initial]\nposition_ned_m = [0.0, 0.0, -5.0]\non_ground = true\n"))
    assert "initial.on_ground = true but initial.position_ned_m[2] = -5.0" in err


def test_velocity_norm(write):
    (err,) = errors_of(write("[initial]\nvelocity_ned_m_s = [80.0, 80.0, 0.0]\n"))
    assert "initial.velocity_ned_m_s = [80.0, 80.0, 0.0] is out of range (|value| = 113.137" in err
    assert "allowed |value| <= 100 m/s" in err


def test_attitude_ranges_per_axis(write):
    s = load_scenario(write("[initial]\nattitude_euler_deg = [10.0, -20.0, 350.0]\n"))
    assert s.initial.attitude_euler_deg == (10.0, -20.0, 350.0)
    (err,) = errors_of(write("[initial]\nattitude_euler_deg = [190.0, 0.0, 0.0]\n"))
    assert "initial.attitude_euler_deg[0] = 190.0 is out of range (allowed -180 <= value <= 180 deg)" in err


def test_release_must_follow_attach(write):
    (err,) = errors_of(write("[payload]\nmass_kg = 3.0\nattach_s = 5.0\nrelease_s = 5.0\n"))
    assert "payload.release_s = 5.0 is out of range (allowed value > payload.attach_s = 5.0 s)" in err


def test_params_must_be_numbers(write):
    (err,) = errors_of(write('[params]\nMPC_XY_P = "fast"\n'))
    assert 'params.MPC_XY_P = "fast" has the wrong type (expected a number [1/s], got a string)' in err


def test_missing_airframe_and_relative_airframe_paths(write, tmp_path, monkeypatch):
    (err,) = errors_of(write("", airframe="nope.toml"))
    assert 'scenario.airframe = "nope.toml" is not an existing file' in err
    (err,) = errors_of(write("", airframe="no_such_bundled_frame"))
    assert 'scenario.airframe = "no_such_bundled_frame" names no bundled airframe' in err
    # the existence check can be turned off; the path is still resolved
    s = load_scenario(write("", airframe="nope.toml"), check_airframe=False)
    assert s.airframe_path == (tmp_path / "nope.toml").resolve()
    # relative to the scenario file, not to the working directory
    sub = tmp_path / "sub"
    sub.mkdir()
    monkeypatch.chdir(sub)
    s = load_scenario(write("", airframe="frame.toml"))
    assert s.airframe_path == (tmp_path / "frame.toml").resolve()


def test_invalid_toml_and_missing_file(write, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario\n")
    (err,) = errors_of(bad)
    assert err.startswith("bad.toml: invalid TOML:")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match="unknown scenario 'absent'"):
        load_scenario("absent")


def test_all_errors_are_reported_together(write):
    path = write("""
        [scenario]
        fidelity = 7
        [wind]
        gust = 1.0
        gust_std_m_s = -1.0
        [initial]
        position_ned_m = [0.0, 0.0, 2.0]
    """)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    errs = info.value.errors
    assert len(errs) == 4, errs
    assert str(info.value).splitlines() == errs
    assert any("scenario.fidelity = 7 is out of range (allowed 1 <= value <= 4)" in e for e in errs)
    assert any("unknown field 'wind.gust'" in e for e in errs)
    assert any("wind.gust_std_m_s = -1.0" in e for e in errs)
    assert any("initial.position_ned_m[2] = 2.0" in e for e in errs)
    assert all(e.startswith("case.toml: ") for e in errs)
    assert isinstance(info.value, ValueError)


# ---------------------------------------------------------------- fidelity ladder


@pytest.mark.parametrize(
    ("fidelity", "motor", "battery", "converter"),
    [
        (1, "ideal", "ideal", "none"),
        (2, "dc", "ideal", "none"),
        (3, "dc", None, "none"),
        (4, "dc", None, "averaged"),
    ],
)
def test_fidelity_sets_powertrain_defaults(write, fidelity, motor, battery, converter):
    p = load_scenario(write(f"[scenario]\nfidelity = {fidelity}\n")).powertrain
    assert (p.motor, p.battery, p.converter) == (motor, battery, converter)


def test_explicit_powertrain_beats_fidelity_default(write):
    body = '[scenario]\nfidelity = 1\n[powertrain]\nmotor = "dc_locked"\nbattery = "thevenin"\n'
    p = load_scenario(write(body)).powertrain
    assert (p.motor, p.battery, p.converter) == ("dc_locked", "thevenin", "none")


def test_fidelity_table_covers_every_level():
    assert sorted(sc.FIDELITY_DEFAULTS) == [1, 2, 3, 4]
    assert sc.FIDELITY_DEFAULTS[1] == {"motor": "ideal", "battery": "ideal", "converter": "none"}


# ---------------------------------------------------------------- overrides


def test_overrides_apply_and_are_validated(write):
    path = write("[scenario]\nseed = 1\n")
    s = load_scenario(path, overrides={"seed": 42, "duration": "12.5", "wind.gust_std_m_s": 2})
    assert (s.meta.seed, s.meta.duration_s, s.wind.gust_std_m_s) == (42, 12.5, 2.0)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides={"seed": -1, "scenario.duration_s": 0, "wind.gusty": 1})
    errs = info.value.errors
    assert (
        "case.toml (override): scenario.seed = -1 is out of range (allowed 0 <= value <= 4294967295)"
    ) in errs
    assert any("scenario.duration_s = 0 is out of range (allowed 0 < value <= 86400 s)" in e for e in errs)
    assert any("unknown field 'wind.gusty' (did you mean: wind.gust_" in e for e in errs)
    assert len(errs) == 3


def test_apply_overrides_copies_and_reaches_the_tables_with_rows():
    data = {"scenario": {"airframe": "x.toml"}, "params": {"MPC_XY_P": 1.0}}
    out = apply_overrides(data, {"params.MPC_Z_P": "2", "sensors.baro_noise_pa": 0.3, "scenario.name": "42"})
    assert out == {
        "scenario": {"airframe": "x.toml", "name": "42"},
        "params": {"MPC_XY_P": 1.0, "MPC_Z_P": 2},
        "sensors": {"baro_noise_pa": 0.3},
    }
    assert data == {"scenario": {"airframe": "x.toml"}, "params": {"MPC_XY_P": 1.0}}
    with pytest.raises(ScenarioError, match=r'override: params.MPC_Z_P = "x" has the wrong type'):
        apply_overrides(data, {"params.MPC_Z_P": "x"})
    with pytest.raises(
        ScenarioError, match=r"override: unknown field 'params.MPC_Z_PP' \(did you mean: params.MPC_Z_P"
    ):
        apply_overrides(data, {"params.MPC_Z_PP": 1.0})
    with pytest.raises(
        ScenarioError,
        match=r"override: params.MIS_TAKEOFF_ALT = -5 is out of range \(allowed 0 <= value <= 80 m\)",
    ):
        apply_overrides(data, {"params.MIS_TAKEOFF_ALT": "-5"})
    with pytest.raises(ScenarioError, match="wrong type"):
        apply_overrides(data, {"seed": "abc"})


# ---------------------------------------------------------------- round trip and schema


def test_to_dict_round_trips_through_toml(write, tmp_path):
    s = load_scenario(
        write("""
        [scenario]
        fidelity = 2
        seed = 7
        [powertrain]
        initial_soc = 0.8
        [payload]
        mass_kg = 3.0
        offset_frd_m = [0.0, 0.0, 0.1]
        model = "force"
        attach_s = 1.0
        release_s = 4.5
        [input]
        mode = "schedule"
        [[input.schedule]]
        t_s = 0.0
        throttle = [0.5, 0.5, 0.5, 0.5]
        [[input.schedule]]
        t_s = 0.000001
        throttle = [0.6, 0.6, 0.6, 0.6]
        [sensors]
        gps_rate_hz = 5
        [autopilot]
        takeoff_s = 1
        mission = [[1.0, 2.0, 3.0]]
        [params]
        MC_ROLL_P = 6.5
        [log]
        path = "out.tlog"
    """)
    )
    doc = s.to_dict()
    assert scenario_from_dict(doc, source_path=s.source_path) == s
    assert doc["powertrain"]["battery"] == "ideal"
    # written out as TOML and read back (every default spelled out)
    again = tmp_path / "again.toml"
    again.write_text(tomli_w.dumps(doc))
    s2 = load_scenario(again)
    assert s2 == s  # equal, name included (written explicitly); source_path is not compared
    assert s2.input.schedule[1][0] == 1
    # a None battery (the airframe's model) survives the round trip
    s3 = load_scenario(write("[scenario]\nfidelity = 4\n"))
    assert s3.to_dict()["powertrain"]["battery"] == "airframe"
    assert scenario_from_dict(s3.to_dict(), source_path=s3.source_path) == s3


def test_to_dict_does_not_alias_the_scenario(write):
    s = load_scenario(write("[autopilot]\nmission = [[1.0, 2.0, 3.0]]\n"))
    s.to_dict()["autopilot"]["mission"][0][0] = 5.0
    assert s.autopilot == {"mission": [[1.0, 2.0, 3.0]]}


def test_schema_matches_the_dataclasses():
    # every schema row has a dataclass field and vice versa, so load and to_dict cannot drift
    for section, (_attr, cls) in sc._SECTIONS.items():
        keys = [s.key for s in sc.SCHEMA if s.path.partition(".")[0] == section and "." in s.path]
        if cls is None:
            assert any(s.path == section for s in sc.SCHEMA)
        else:
            assert keys == [f.name for f in dataclasses.fields(cls)], section
    scenario_fields = {f.name for f in dataclasses.fields(sc.Scenario)}
    assert {attr for attr, _ in sc._SECTIONS.values()} == scenario_fields - {"airframe_path", "source_path"}
    assert "wind.gust_std_m_s" in sc.describe_schema()


# ---------------------------------------------------------------- bundled scenarios


def test_list_scenarios_lists_the_bundled_ones():
    listed = dict(list_scenarios())
    assert {"hover", "drop", "paper_hover"} <= set(listed)
    assert listed["hover"] == "Default quad-X hovering on its full powertrain (open-loop hover command)"
    assert all(listed[n] for n in ("drop", "paper_hover"))


def test_bundled_scenarios_validate():
    # the airframe files belong to vehicle/; their existence is tested where they are written
    hover = load_scenario("hover", check_airframe=False)
    meta = hover.meta
    assert (meta.airframe, meta.fidelity, meta.seed, meta.duration_s) == ("iris", 4, 1, 30.0)
    assert hover.input.mode == "hover" and hover.input.armed
    assert hover.airframe_path.parts[-2:] == ("airframes", "iris.toml")
    drop = load_scenario("drop", check_airframe=False)
    assert drop.initial.position_ned_m[2] == -10.0 and drop.initial.on_ground is False
    assert (drop.input.mode, drop.input.armed, drop.meta.duration_s) == ("none", False, 5.0)
    paper = load_scenario("paper_hover", check_airframe=False)
    assert (paper.meta.airframe, paper.meta.fidelity, paper.meta.duration_s) == ("paper", 3, 10.0)
    assert paper.input.mode == "hover" and paper.powertrain.converter == "none"
    for name, _ in list_scenarios():
        tomllib.loads((Path(hover.source_path).parent / f"{name}.toml").read_text())
