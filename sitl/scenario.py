"""Scenario files: loading and strict validation of scenario TOML into frozen dataclasses.

A scenario says *what to simulate*: which airframe, at which fidelity level (the paper's Table 1),
for how long, from which initial state, in which wind, with which open-loop motor input, and how
to log. Everything is SI; the units of every field are in the schema table below (``SCHEMA``).

Validation is declarative: ``SCHEMA`` is one table of :class:`FieldSpec` rows (dotted path, kind,
default, allowed range or choices, unit, description) and the engine of ``common.schema`` walks it
for every section. This module holds the rows, the dataclasses and the loader.
A handful of rules that relate two fields (``_RULES``) run after the per-field checks. All errors
in a file are collected and raised together as one :class:`ScenarioError`, one per line, each
naming the file, the dotted field, the bad value and what is allowed, e.g.::

    hover.toml: wind.gust_std_m_s = -1.0 is out of range (allowed 0 <= value <= 30 m/s)

Public API
----------
``load_scenario(source, overrides=None, *, check_airframe=True) -> Scenario``
``scenario_from_dict(data, *, source_path=None, check_airframe=True, label=None) -> Scenario``
``apply_overrides(data, overrides, *, label="override") -> dict``
``list_scenarios() -> list[tuple[str, str]]``, ``list_airframes() -> list[str]``
``resolve_airframe(airframe, base_dir=None) -> Path``, ``airframe_argument(text) -> str``
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from common.schema import (
    INVALID,
    KINDS,
    REQUIRED,
    Derived,
    Err,
    FieldSpec,
    Range,
    check_value,
    describe_rows,
    fmt_value,
    not_text,
    resolve,
    type_name,
)
from sitl.autopilot.estimator import DEFAULT_ESTIMATOR, ESTIMATORS
from sitl.autopilot.params import MAV_PARAM_TYPE_INT32, PARAMS, ParamDef
from vehicle.airframe import AirframeError, load_airframe
from vehicle.sensors import sensor_rows

__all__ = [
    "FIDELITY_DEFAULTS",
    "OVERRIDE_ALIASES",
    "SCHEMA",
    "ClockConfig",
    "ControllerConfig",
    "Derived",
    "FieldSpec",
    "InitialState",
    "LogConfig",
    "OpenLoopInput",
    "PayloadConfig",
    "PowertrainChoice",
    "Range",
    "Scenario",
    "ScenarioError",
    "ScenarioMeta",
    "WindConfig",
    "airframe_argument",
    "apply_overrides",
    "describe_schema",
    "list_airframes",
    "list_scenarios",
    "load_scenario",
    "resolve_airframe",
    "scenario_from_dict",
]

US_PER_S = 1_000_000  # simulation time is an integer count of microseconds

# The fidelity ladder (SYSTEM.md §4.3, the paper's Table 1) decides the powertrain defaults.
# One table, so the ladder is declared once; an explicit [powertrain] key always wins.
# battery "airframe" = the battery model named in the airframe file (PowertrainChoice.battery None).
FIDELITY_DEFAULTS: dict[int, dict[str, str]] = {
    1: {"motor": "ideal", "battery": "ideal", "converter": "none"},  # ideal motor, ideal power
    2: {"motor": "dc", "battery": "ideal", "converter": "none"},  # DC motor, ideal power
    3: {"motor": "dc", "battery": "airframe", "converter": "none"},  # DC motor, battery
    4: {"motor": "dc", "battery": "airframe", "converter": "averaged"},  # + DC/DC converter
}

# Short names the CLI may use for overrides (``--seed``, ``--duration``).
OVERRIDE_ALIASES: dict[str, str] = {
    "seed": "scenario.seed",
    "duration": "scenario.duration_s",
    "duration_s": "scenario.duration_s",
}


class ScenarioError(ValueError):
    """A scenario file (or override) is invalid.

    ``errors`` holds one message per problem; ``str(err)`` is those messages, one per line.
    """

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors: list[str] = list(errors)
        super().__init__("\n".join(self.errors))


# --------------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------------
# The schema table
# --------------------------------------------------------------------------------------------


def _divides_one_second(rate_hz: int) -> str | None:
    # the physics step must be an integer number of µs (one integer clock, convention 7)
    if US_PER_S % rate_hz:
        return (
            f"does not divide {US_PER_S} exactly (the physics step must be a whole number of µs; "
            "e.g. 250, 500, 1000, 2000, 4000 Hz)"
        )
    return None


def _schedule_to_model(items: Sequence[Mapping[str, Any]]) -> tuple[tuple[int, tuple[float, ...]], ...]:
    return tuple((round(it["t_s"] * US_PER_S), tuple(it["throttle"])) for it in items)


def _schedule_to_doc(schedule: Sequence[tuple[int, Sequence[float]]]) -> list[dict[str, Any]] | None:
    if not schedule:
        return None  # absent, not an empty array: a schedule only exists with mode = "schedule"
    return [{"t_s": t_us / US_PER_S, "throttle": list(th)} for t_us, th in schedule]


def _battery_to_model(v: str) -> str | None:
    return None if v == "airframe" else v


def _battery_to_doc(v: str | None) -> str:
    return "airframe" if v is None else v


_UNIT = Range(0.0, 1.0)
_POS = Range(-1e4, 1e4)


def _integral(value: float) -> str | None:
    return None if float(value).is_integer() else "is not an integer (the parameter is INT32)"


def _param_row(d: ParamDef) -> FieldSpec:
    return FieldSpec(
        d.name,
        "float",
        None,
        Range(d.lo, d.hi),
        unit="" if d.unit == "-" else d.unit,
        description=d.description,
        check=_integral if d.type == MAV_PARAM_TYPE_INT32 else None,
    )


_PARAM_ROWS: tuple[FieldSpec, ...] = tuple(_param_row(d) for d in PARAMS)


def _param_hi(name: str) -> float:
    return next(d.hi for d in PARAMS if d.name == name)


_SCHEDULE_ITEM: tuple[FieldSpec, ...] = (
    FieldSpec(
        "t_s",
        "float",
        REQUIRED,
        Range(0.0),
        unit="s",
        description="time the throttle takes effect, strictly increasing",
    ),
    FieldSpec(
        "throttle",
        "vector",
        REQUIRED,
        _UNIT,
        size=4,
        description="normalised motor commands 0..1, PX4 quad-X order",
    ),
)

_AUTOPILOT_ROWS: tuple[FieldSpec, ...] = (
    FieldSpec("enabled", "bool", None, description="fly the embedded autopilot (with defaults)"),
    FieldSpec(
        "takeoff_s",
        "float",
        None,
        Range(0.0, 86400.0),
        unit="s",
        description="arm and take off at this time (absent: stay on the ground)",
    ),
    FieldSpec(
        "takeoff_alt_m",
        "float",
        None,
        Range(0.0, 500.0, lo_open=True, note="the takeoff command's limit"),
        unit="m",
        description="takeoff altitude above home (absent: MIS_TAKEOFF_ALT)",
    ),
    FieldSpec(
        "mission",
        "vector_array",
        None,
        (_POS, _POS, Range(0.0, 500.0, lo_open=True, note="altitude above home")),
        unit="m",
        size=3,
        description="waypoints [north, east, altitude above home], flown after takeoff",
    ),
    FieldSpec(
        "mission_hold_s", "float", None, Range(0.0, 3600.0), unit="s", description="hold at each waypoint"
    ),
    FieldSpec(
        "mission_speed_m_s",
        "float",
        None,
        Range(0.0, _param_hi("MPC_XY_VEL_MAX"), lo_open=True, note="MPC_XY_VEL_MAX's range"),
        unit="m/s",
        description="DO_CHANGE_SPEED before the first waypoint (absent: MPC_XY_CRUISE)",
    ),
    FieldSpec("return_after_mission", "bool", None, description="a NAV_RETURN_TO_LAUNCH item at the end"),
    FieldSpec(
        "estimator",
        "str",
        None,
        choices=ESTIMATORS,
        description=f"state estimator: ekf (on the sensors) or truth (absent: {DEFAULT_ESTIMATOR})",
    ),
)

SCHEMA: tuple[FieldSpec, ...] = (
    # [scenario]
    FieldSpec(
        "scenario.name",
        "str",
        Derived(("$stem",), lambda stem: stem, "the file stem"),
        description="scenario name",
    ),
    FieldSpec("scenario.description", "str", "", description="one-line description"),
    FieldSpec(
        "scenario.airframe",
        "str",
        REQUIRED,
        description="bundled airframe name (vehicle/airframes/<name>.toml) or path to a .toml, "
        "relative to the scenario file",
    ),
    FieldSpec(
        "scenario.fidelity",
        "int",
        4,
        Range(1, 4),
        description="fidelity level 1..4 (paper Table 1); sets the powertrain defaults",
    ),
    FieldSpec("scenario.seed", "int", 0, Range(0, 2**32 - 1), description="seed of every random draw"),
    FieldSpec(
        "scenario.duration_s",
        "float",
        30.0,
        Range(0.0, 86400.0, lo_open=True),
        unit="s",
        description="simulated duration",
    ),
    FieldSpec(
        "scenario.physics_rate_hz",
        "int",
        1000,
        Range(100, 10000),
        unit="Hz",
        description="physics step rate; must divide 1000000",
        check=_divides_one_second,
    ),
    # [powertrain]
    FieldSpec(
        "powertrain.motor",
        "str",
        Derived(("scenario.fidelity",), lambda f: FIDELITY_DEFAULTS[f]["motor"], "FIDELITY_DEFAULTS"),
        choices=("ideal", "dc", "dc_locked"),
        description="motor model: ideal first-order, DC machine, or DC with the paper's locked shaft",
    ),
    FieldSpec(
        "powertrain.battery",
        "str",
        Derived(("scenario.fidelity",), lambda f: FIDELITY_DEFAULTS[f]["battery"], "FIDELITY_DEFAULTS"),
        choices=("ideal", "shepherd", "thevenin", "airframe"),
        description="battery model; 'airframe' = the airframe file's own model",
        to_model=_battery_to_model,
        to_doc=_battery_to_doc,
    ),
    FieldSpec(
        "powertrain.converter",
        "str",
        Derived(("scenario.fidelity",), lambda f: FIDELITY_DEFAULTS[f]["converter"], "FIDELITY_DEFAULTS"),
        choices=("none", "averaged", "switched"),
        description="DC/DC converter to the 5 V rail",
    ),
    FieldSpec("powertrain.initial_soc", "float", 1.0, _UNIT, description="initial battery state of charge"),
    FieldSpec(
        "powertrain.thermal",
        "bool",
        True,
        description="run the airframe's [thermal] models (false: every part held at the ambient)",
    ),
    # an imported battery model (bridges/fmi/import_battery.py) in place of the built-in pack
    FieldSpec(
        "powertrain.battery_fmu",
        "str",
        None,
        description="FMI 2.0 co-simulation FMU of the battery, path relative to the scenario file "
        "(absent: the built-in pack); its variables are checked when the simulation starts",
    ),
    FieldSpec(
        "powertrain.battery_fmu_current", "str", "current", description="battery FMU input: current [A]"
    ),
    FieldSpec(
        "powertrain.battery_fmu_temperature",
        "str",
        "temperature",
        description='battery FMU input: pack temperature [K or degC]; "" if it has none',
    ),
    FieldSpec(
        "powertrain.battery_fmu_voltage", "str", "voltage", description="battery FMU output: terminal V [V]"
    ),
    FieldSpec("powertrain.battery_fmu_soc", "str", "soc", description="battery FMU output: SoC [1]"),
    FieldSpec(
        "powertrain.battery_fmu_resistance_ohm",
        "float",
        0.0,
        Range(0.0, 10.0),
        unit="ohm",
        description="series resistance the bus solve puts behind the FMU's terminal voltage",
    ),
    FieldSpec(
        "powertrain.battery_fmu_step_s",
        "float",
        None,
        Range(0.0, 1.0, lo_open=True),
        unit="s",
        description="coupling interval of the battery FMU, a multiple of the physics step (absent: one step)",
    ),
    FieldSpec(
        "powertrain.battery_fmu_start",
        "number_table",
        {},
        description="start values of the battery FMU's parameters (name = number)",
    ),
    # [controller]: a controller FMU in place of the embedded autopilot (bridges/fmi/import_controller.py)
    FieldSpec(
        "controller.fmu",
        "str",
        None,
        description="FMI 2.0 co-simulation FMU that flies the vehicle from the HIL_SENSOR quantities "
        "(path relative to the scenario file); checked when the run starts",
    ),
    FieldSpec(
        "controller.rate_hz",
        "int",
        250,
        Range(1, 10000),
        unit="Hz",
        description="controller FMU step rate; must divide the physics rate",
    ),
    FieldSpec("controller.armed", "bool", True, description="motors armed while the controller FMU flies"),
    FieldSpec(
        "controller.inputs",
        "table",
        {},
        description="FMU input name = HIL_SENSOR field (xacc .. zmag, abs_pressure, pressure_alt, ...)",
    ),
    FieldSpec("controller.outputs", "table", {}, description="FMU output name = throttle_0 .. throttle_3"),
    FieldSpec(
        "controller.start", "number_table", {}, description="start values of the controller FMU's parameters"
    ),
    # [clock]
    FieldSpec(
        "clock.mode",
        "str",
        "lockstep",
        choices=("lockstep", "realtime", "speedup"),
        description="pacing of simulated time against wall time",
    ),
    FieldSpec(
        "clock.speedup",
        "float",
        1.0,
        Range(0.01, 1000.0),
        description="sim-time / wall-time factor in speedup mode",
    ),
    # [initial]
    FieldSpec(
        "initial.position_ned_m",
        "vector",
        [0.0, 0.0, 0.0],
        (_POS, _POS, Range(-1e4, 0.0, note="z is down and the ground is at z = 0")),
        unit="m",
        size=3,
        description="initial position of the body reference point, NED",
    ),
    FieldSpec(
        "initial.velocity_ned_m_s",
        "vector",
        [0.0, 0.0, 0.0],
        unit="m/s",
        size=3,
        norm=Range(hi=100.0),
        description="initial velocity, NED",
    ),
    FieldSpec(
        "initial.attitude_euler_deg",
        "vector",
        [0.0, 0.0, 0.0],
        (Range(-180.0, 180.0), Range(-180.0, 180.0), Range(-360.0, 360.0)),
        unit="deg",
        size=3,
        description="initial roll, pitch, yaw (body FRD -> NED)",
    ),
    FieldSpec(
        "initial.on_ground",
        "bool",
        Derived(("initial.position_ned_m",), lambda p: p[2] == 0.0, "true if z == 0"),
        description="start resting on the ground",
    ),
    # [payload]
    FieldSpec("payload.mass_kg", "float", 0.0, Range(0.0, 50.0), unit="kg", description="payload mass"),
    FieldSpec(
        "payload.offset_frd_m",
        "vector",
        [0.0, 0.0, 0.0],
        Range(-2.0, 2.0),
        unit="m",
        size=3,
        description="payload position relative to the body reference point, FRD",
    ),
    FieldSpec(
        "payload.model",
        "str",
        "mass",
        choices=("mass", "force"),
        description="'mass' = rigid mass and inertia; 'force' = the paper library's force-only payload",
    ),
    FieldSpec(
        "payload.attach_s", "float", 0.0, Range(0.0), unit="s", description="time the payload attaches"
    ),
    FieldSpec(
        "payload.release_s",
        "float",
        None,
        Range(0.0),
        unit="s",
        description="time the payload is released (> attach_s); absent = never",
    ),
    # [wind]
    FieldSpec(
        "wind.velocity_ned_m_s",
        "vector",
        [0.0, 0.0, 0.0],
        Range(-50.0, 50.0),
        unit="m/s",
        size=3,
        description="mean wind velocity, NED",
    ),
    FieldSpec(
        "wind.gust_std_m_s",
        "float",
        0.0,
        Range(0.0, 30.0),
        unit="m/s",
        description="gust standard deviation per axis",
    ),
    FieldSpec(
        "wind.gust_tau_s", "float", 2.0, Range(0.01, 600.0), unit="s", description="gust correlation time"
    ),
    # [environment]
    FieldSpec(
        "environment.temperature_c",
        "float",
        None,
        Range(-60.0, 60.0),
        unit="degC",
        description="ambient air temperature: the thermal models' ambient and the air density "
        "(ISA pressure at home); absent = the airframe's reference temperature, density unscaled",
    ),
    # [battery] the pack's condition
    FieldSpec(
        "battery.soh",
        "float",
        1.0,
        Range(0.05, 1.0),
        description="state of health: capacity x soh, resistances x (1 + 5 (1 - soh))",
    ),
    # [input] open-loop motor input, used until the autopilot exists
    FieldSpec(
        "input.mode",
        "str",
        "hover",
        choices=("hover", "schedule", "none"),
        description="'hover' = simulator computes the hover command; 'schedule' = [[input.schedule]]",
    ),
    FieldSpec("input.armed", "bool", True, description="motors armed"),
    FieldSpec(
        "input.schedule",
        "table_array",
        [],
        items=_SCHEDULE_ITEM,
        description="[[input.schedule]] tables of t_s [s] and throttle (4 x 0..1, PX4 order)",
        to_model=_schedule_to_model,
        to_doc=_schedule_to_doc,
    ),
    # [sensors]: the rows of vehicle.sensors (a key given overrides SensorParams' default)
    FieldSpec(
        "sensors",
        "table",
        {},
        items=sensor_rows(),
        description="sensor rates, noise and GPS status (vehicle.sensors.SensorParams)",
    ),
    # [log]
    FieldSpec("log.rate_hz", "float", 50.0, Range(1.0, 1000.0), unit="Hz", description="logging rate"),
    FieldSpec("log.path", "str", None, description="log file path; absent = no file"),
    # [autopilot]: the scenario's script for the embedded autopilot (sitl.embedded); a non-empty
    # table selects that autopilot, so only the keys given are kept
    FieldSpec("autopilot", "table", {}, items=_AUTOPILOT_ROWS, description="embedded autopilot script"),
    # [params]: autopilot parameters by PX4 name, with the ranges of sitl.autopilot.params
    FieldSpec("params", "table", {}, items=_PARAM_ROWS, description="autopilot parameters, name = number"),
)

_SPECS_BY_PATH: dict[str, FieldSpec] = {s.path: s for s in SCHEMA}


# Rules relating two or more fields. Each gets the resolved document-form values and an error
# callback; values already reported wrong are INVALID and the rule skips them.
def _rule_release_after_attach(r: Mapping[str, Any], err: Err) -> None:
    attach, release = r["payload.attach_s"], r["payload.release_s"]
    if INVALID not in (attach, release) and release is not None and not release > attach:
        err(
            f"payload.release_s = {fmt_value(release)} is out of range "
            f"(allowed value > payload.attach_s = {fmt_value(attach)} s)"
        )


def _rule_schedule(r: Mapping[str, Any], err: Err) -> None:
    mode, schedule = r["input.mode"], r["input.schedule"]
    if INVALID in (mode, schedule):
        return
    if mode == "schedule" and not schedule:
        err('input.mode = "schedule" needs at least one [[input.schedule]] table (t_s, throttle)')
    if mode != "schedule" and schedule:
        err(f'input.schedule is given but input.mode = {fmt_value(mode)} (set input.mode = "schedule")')
    # compare the integer µs that the simulation will use, so two times that round together collide
    for i in range(1, len(schedule)):
        t, prev = schedule[i]["t_s"], schedule[i - 1]["t_s"]
        if round(t * US_PER_S) <= round(prev * US_PER_S):
            err(
                f"input.schedule[{i}].t_s = {fmt_value(t)} is not strictly increasing "
                f"(allowed value > input.schedule[{i - 1}].t_s = {fmt_value(prev)} s)"
            )


def _rule_on_ground(r: Mapping[str, Any], err: Err) -> None:
    pos, on_ground = r["initial.position_ned_m"], r["initial.on_ground"]
    if INVALID not in (pos, on_ground) and on_ground and pos[2] != 0.0:
        err(
            f"initial.on_ground = true but initial.position_ned_m[2] = {fmt_value(pos[2])} "
            "(on the ground means z = 0 m; set on_ground = false to start in the air)"
        )


def _rule_mission_takeoff_alt(r: Mapping[str, Any], err: Err) -> None:
    # with a mission, takeoff_alt_m becomes MIS_TAKEOFF_ALT (sitl.embedded.run_scenario_script)
    table = r["autopilot"]
    if table is INVALID or not table.get("mission") or "takeoff_alt_m" not in table:
        return
    row = next(row for row in _PARAM_ROWS if row.path == "MIS_TAKEOFF_ALT")
    alt = table["takeoff_alt_m"]
    if not row.range.contains(alt):  # type: ignore[union-attr]
        err(
            f"autopilot.takeoff_alt_m = {fmt_value(alt)} is out of range with a mission "
            f"(allowed {row.range.describe(row.unit)}, the range of MIS_TAKEOFF_ALT)"  # type: ignore[union-attr]
        )


def _rule_one_flyer(r: Mapping[str, Any], err: Err) -> None:
    # a controller FMU replaces the embedded autopilot: a scenario names one or the other
    table, fmu = r["autopilot"], r["controller.fmu"]
    if fmu is INVALID or table is INVALID or not fmu or not table:
        return
    if table.get("enabled", True) is not False:
        err(
            f"controller.fmu = {fmt_value(fmu)} and an [autopilot] table both fly the vehicle "
            "(remove one, or set autopilot.enabled = false)"
        )


_RULES: tuple[Callable[[Mapping[str, Any], Err], None], ...] = (
    _rule_release_after_attach,
    _rule_schedule,
    _rule_on_ground,
    _rule_mission_takeoff_alt,
    _rule_one_flyer,
)


def describe_schema() -> str:
    """The schema as a plain-text table (for ``sitl check --help`` or docs)."""
    return describe_rows(SCHEMA)


# --------------------------------------------------------------------------------------------
# Dataclasses
# --------------------------------------------------------------------------------------------

Vec3 = tuple[float, float, float]
Throttle = tuple[float, float, float, float]


@dataclass(frozen=True)
class ScenarioMeta:
    """[scenario]: name, airframe, fidelity level, seed, duration [s], physics rate [Hz]."""

    name: str
    description: str
    airframe: str  # as written in the file; the resolved file is Scenario.airframe_path
    fidelity: int  # 1..4
    seed: int  # 0..2**32-1
    duration_s: float  # [s]
    physics_rate_hz: int  # [Hz], divides 1_000_000


@dataclass(frozen=True)
class PowertrainChoice:
    """[powertrain]: which model of each component; defaults from FIDELITY_DEFAULTS."""

    motor: str  # "ideal" | "dc" | "dc_locked"
    battery: str | None  # "ideal" | "shepherd" | "thevenin" | None = the airframe file's model
    converter: str  # "none" | "averaged" | "switched"
    initial_soc: float  # [-] 0..1
    thermal: bool = True  # the airframe's [thermal] models run (if it has them)
    battery_fmu: str | None = None  # imported battery FMU (path as written), None = built-in pack
    battery_fmu_current: str = "current"  # FMU variable names
    battery_fmu_temperature: str = "temperature"  # "" = the FMU has no temperature input
    battery_fmu_voltage: str = "voltage"
    battery_fmu_soc: str = "soc"
    battery_fmu_resistance_ohm: float = 0.0  # [ohm]
    battery_fmu_step_s: float | None = None  # [s], None = one physics step
    battery_fmu_start: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ControllerConfig:
    """[controller]: a controller FMU (path as written, None = none), its rate [Hz] and mapping."""

    fmu: str | None
    rate_hz: int  # [Hz], divides the physics rate
    armed: bool
    inputs: dict[str, Any]  # FMU input -> HIL_SENSOR field
    outputs: dict[str, Any]  # FMU output -> "throttle_k"
    start: dict[str, float]


@dataclass(frozen=True)
class ClockConfig:
    """[clock]: pacing mode and speed-up factor [-]."""

    mode: str  # "lockstep" | "realtime" | "speedup"
    speedup: float  # [-] sim time / wall time in "speedup" mode


@dataclass(frozen=True)
class InitialState:
    """[initial]: initial pose and velocity (NED, FRD -> NED Euler angles)."""

    position_ned_m: Vec3  # [m, NED], z <= 0
    velocity_ned_m_s: Vec3  # [m/s, NED]
    attitude_euler_deg: Vec3  # [deg] roll, pitch, yaw
    on_ground: bool


@dataclass(frozen=True)
class PayloadConfig:
    """[payload]: mass [kg], offset [m, FRD], model, attach/release times [s]."""

    mass_kg: float  # [kg]
    offset_frd_m: Vec3  # [m, FRD] from the body reference point
    model: str  # "mass" | "force"
    attach_s: float  # [s]
    release_s: float | None  # [s], None = never released


@dataclass(frozen=True)
class WindConfig:
    """[wind]: mean wind [m/s, NED] and gusts (std [m/s], correlation time [s])."""

    velocity_ned_m_s: Vec3  # [m/s, NED]
    gust_std_m_s: float  # [m/s]
    gust_tau_s: float  # [s]


@dataclass(frozen=True)
class OpenLoopInput:
    """[input]: open-loop motor input used until the autopilot exists.

    ``schedule`` is ``((t_us, (u0, u1, u2, u3)), ...)``: integer µs, strictly increasing, throttle
    0..1 in PX4 quad-X order; empty unless ``mode == "schedule"``.
    """

    mode: str  # "hover" | "schedule" | "none"
    armed: bool
    schedule: tuple[tuple[int, Throttle], ...]


@dataclass(frozen=True)
class EnvironmentConfig:
    """[environment]: ambient air temperature [degC] (None = the airframe's reference)."""

    temperature_c: float | None = None


@dataclass(frozen=True)
class BatteryCondition:
    """[battery]: state of health [-] of the pack (1 = new)."""

    soh: float = 1.0


@dataclass(frozen=True)
class LogConfig:
    """[log]: rate [Hz] and optional file path."""

    rate_hz: float  # [Hz]
    path: str | None


# section of the document -> (attribute of Scenario, dataclass; None = the value itself)
_SECTIONS: dict[str, tuple[str, type | None]] = {
    "scenario": ("meta", ScenarioMeta),
    "powertrain": ("powertrain", PowertrainChoice),
    "controller": ("controller", ControllerConfig),
    "clock": ("clock", ClockConfig),
    "initial": ("initial", InitialState),
    "payload": ("payload", PayloadConfig),
    "wind": ("wind", WindConfig),
    "environment": ("environment", EnvironmentConfig),
    "battery": ("battery", BatteryCondition),
    "input": ("input", OpenLoopInput),
    "sensors": ("sensors", None),
    "log": ("log", LogConfig),
    "autopilot": ("autopilot", None),
    "params": ("params", None),
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``sensors``, ``autopilot`` and ``params`` are private deep copies of
    the raw tables (validated by their own modules); treat them as read-only."""

    meta: ScenarioMeta
    powertrain: PowertrainChoice
    clock: ClockConfig
    initial: InitialState
    payload: PayloadConfig
    wind: WindConfig
    input: OpenLoopInput
    log: LogConfig
    sensors: dict[str, Any]
    autopilot: dict[str, Any]
    params: dict[str, float]
    controller: ControllerConfig
    airframe_path: Path  # resolved airframe TOML (exists unless loaded with check_airframe=False)
    source_path: Path | None = field(default=None, compare=False)  # None when built from a dict
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    battery: BatteryCondition = field(default_factory=BatteryCondition)

    @property
    def physics_dt_us(self) -> int:
        """Physics step [µs] (exact: the rate divides 1_000_000)."""
        return US_PER_S // self.meta.physics_rate_hz

    @property
    def duration_us(self) -> int:
        """Simulated duration [µs], rounded to the nearest µs."""
        return round(self.meta.duration_s * US_PER_S)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a complete TOML document (every default written out).

        ``scenario_from_dict(s.to_dict(), source_path=s.source_path) == s``; the result can be
        written with ``tomli_w``. ``scenario.airframe`` is written as in the source file.
        """
        doc: dict[str, Any] = {}
        for spec in SCHEMA:
            section, _, key = spec.path.partition(".")
            attr, _cls = _SECTIONS[section]
            obj = getattr(self, attr)
            value = getattr(obj, key) if key else obj
            value = (spec.to_doc or KINDS[spec.kind].to_doc)(value)
            if value is None:
                continue  # TOML has no null: an absent optional field
            if key:
                doc.setdefault(section, {})[key] = value
            else:
                doc[section] = value
        return doc


# --------------------------------------------------------------------------------------------
# Files and resources
# --------------------------------------------------------------------------------------------


def _scenario_dir() -> Path:
    return Path(str(resources.files("sitl") / "data" / "scenarios"))


def _airframe_dir() -> Path:
    return Path(str(resources.files("vehicle") / "airframes"))


def _looks_like_path(s: str) -> bool:
    return "/" in s or "\\" in s or s.endswith(".toml")


def list_airframes() -> list[str]:
    """Names of the bundled airframes (``vehicle/airframes/<name>.toml``), sorted."""
    d = _airframe_dir()
    return sorted(p.stem for p in d.glob("*.toml")) if d.is_dir() else []


def resolve_airframe(airframe: str, base_dir: Path | None = None) -> Path:
    """Path of an airframe TOML: a bundled name (``"iris"``) or a path (relative to ``base_dir``,
    normally the scenario file's folder; the working directory if None). Existence not checked."""
    if _looks_like_path(airframe):
        p = Path(airframe).expanduser()
        if not p.is_absolute():
            p = (base_dir or Path.cwd()) / p
        return p.resolve()
    return _airframe_dir() / f"{airframe}.toml"


def airframe_argument(airframe: str) -> str:
    """A command line's airframe (``--airframe``): a path is made absolute against the working
    directory (a scenario file's own ``scenario.airframe`` is relative to that file); a bundled
    name is kept."""
    return str(resolve_airframe(airframe, Path.cwd())) if _looks_like_path(airframe) else airframe


def _airframe_problem(airframe: str, path: Path) -> str | None:
    if path.is_file():
        return None
    if _looks_like_path(airframe):
        return f"is not an existing file (resolved to {path})"
    names = ", ".join(list_airframes()) or "none installed"
    return f"names no bundled airframe (bundled: {names}; or give a path to a .toml file)"


def list_scenarios() -> list[tuple[str, str]]:
    """Bundled scenarios as ``(name, description)``, sorted by name; the name is what
    :func:`load_scenario` accepts."""
    out = []
    for p in sorted(_scenario_dir().glob("*.toml")):
        try:
            meta = tomllib.loads(p.read_text(encoding="utf-8")).get("scenario", {})
            desc = meta.get("description", "") if isinstance(meta, dict) else ""
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            desc = f"(unreadable: {e})"
        out.append((p.stem, str(desc)))
    return out


def _resolve_source(source: str | Path) -> Path:
    if isinstance(source, Path) or _looks_like_path(source):
        p = Path(source).expanduser()
        if not p.is_file():
            raise ScenarioError([f"{source}: no such scenario file"])
        return p
    p = _scenario_dir() / f"{source}.toml"
    if not p.is_file():
        names = ", ".join(n for n, _ in list_scenarios()) or "none"
        raise ScenarioError(
            [f"unknown scenario '{source}' (bundled: {names}; or give a path to a .toml file)"]
        )
    return p


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------


def _set_path(doc: dict[str, Any], path: str, value: object) -> None:
    *parents, leaf = path.split(".")
    node = doc
    for p in parents:
        nxt = node.get(p)
        if not isinstance(nxt, dict):
            nxt = node[p] = {}
        node = nxt
    node[leaf] = value


_UNCHECKED: Any = object()  # an override into a pass-through table: any value


def _override_spec(path: str) -> FieldSpec | None:
    """The schema row an override path targets; pass-through sections accept any sub-key
    (``params.<name>`` must still be a number)."""
    if path in _SPECS_BY_PATH:
        return _SPECS_BY_PATH[path]
    section, dot, key = path.partition(".")
    spec = _SPECS_BY_PATH.get(section)
    if spec is None or not dot:
        return None
    if spec.kind == "number_table":
        return FieldSpec(path, "float", range=Range(), description=spec.description)
    if spec.kind == "table":
        if not spec.items:
            return _UNCHECKED
        row = next((r for r in spec.items if r.path == key), None)
        return None if row is None else dataclasses.replace(row, path=path)
    return None


# every path an override may name: the rows and the keys of the tables with rows
_OVERRIDE_PATHS: list[str] = list(_SPECS_BY_PATH) + [
    f"{spec.path}.{row.path}" for spec in SCHEMA if spec.kind == "table" for row in spec.items
]


def _parse_literal(text: str) -> object:
    """A CLI string as a TOML value ("5" -> 5, "2.5" -> 2.5, "true" -> True); else the string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(
    data: Mapping[str, Any], overrides: Mapping[str, object], *, label: str = "override"
) -> dict[str, Any]:
    """Return a copy of the scenario document ``data`` with ``overrides`` applied.

    Keys are dotted paths (``"scenario.seed"``, ``"wind.gust_std_m_s"``) or an alias from
    ``OVERRIDE_ALIASES`` (``"seed"``, ``"duration"``). Values are in document units (s, m, ...);
    strings are read as TOML literals for non-string fields (CLI text ``"5"`` -> ``5``). Each value
    is checked against its schema row now (type, range, choices); cross-field rules run when the
    document is loaded. Raises :class:`ScenarioError` listing every bad override.
    """
    doc = copy.deepcopy(dict(data))
    errors: list[str] = []

    def err(msg: str) -> None:
        errors.append(f"{label}: {msg}")

    for key, value in overrides.items():
        path = OVERRIDE_ALIASES.get(key, key)
        spec = _override_spec(path)
        if spec is None:
            close = difflib.get_close_matches(path, _OVERRIDE_PATHS + list(OVERRIDE_ALIASES), n=3)
            hint = f"did you mean: {', '.join(close)}" if close else f"known: {', '.join(_SPECS_BY_PATH)}"
            err(f"unknown field '{path}' ({hint})")
            continue
        if spec is not _UNCHECKED:
            if isinstance(value, str) and spec.kind != "str":
                value = _parse_literal(value)
            if check_value(spec, value, path, err) is INVALID:
                continue
        _set_path(doc, path, copy.deepcopy(value))
    if errors:
        raise ScenarioError(errors)
    return doc


# Checks of what a loaded scenario refers to beyond its own fields: ``check(scenario) -> [problem]``,
# one line each, run by scenario_from_dict (with check_airframe). The FMI bridge registers the check
# of imported FMUs (file, variable names, units, causality) when it is imported (bridges/fmi).
LOAD_CHECKS: list[Callable[[Scenario], list[str]]] = []


def scenario_from_dict(
    data: Mapping[str, Any],
    *,
    source_path: str | Path | None = None,
    check_airframe: bool = True,
    label: str | None = None,
) -> Scenario:
    """Validate a scenario document (the parsed TOML) and build the :class:`Scenario`.

    source_path: the file it came from; gives the default name (file stem), the folder that
        relative airframe paths are resolved against, and the label of error messages.
    check_airframe: if False, the airframe file need not exist (``airframe_path`` is still set).
    Raises :class:`ScenarioError` with every problem found, one per line.
    """
    src = Path(source_path) if source_path is not None else None
    label = label or (src.name if src else "<scenario>")
    errors: list[str] = []

    def err(msg: str) -> None:
        errors.append(f"{label}: {msg}")

    if not isinstance(data, Mapping):
        raise ScenarioError([f"{label}: a scenario must be a table, got {type_name(data)}"])
    ctx = {"$stem": src.stem if src else "scenario"}
    resolved = resolve(data, SCHEMA, "", err, ctx)
    for rule in _RULES:
        rule(resolved, err)

    airframe = resolved["scenario.airframe"]
    airframe_path = Path()
    if airframe is not INVALID:
        airframe_path = resolve_airframe(airframe, src.parent if src else None)
        problem = _airframe_problem(airframe, airframe_path) if check_airframe else None
        if problem:
            err(f"scenario.airframe = {fmt_value(airframe)} {problem}")
        elif check_airframe:
            try:  # every airframe field and its physics, now rather than when the vehicle is built
                load_airframe(airframe_path)
            except AirframeError as e:
                errors.extend(str(e).splitlines())
    if errors:
        raise ScenarioError(errors)

    sections: dict[str, dict[str, Any]] = {}
    top: dict[str, Any] = {}
    for spec in SCHEMA:
        section, _, key = spec.path.partition(".")
        value = resolved[spec.path]
        if spec.to_model is not None:
            value = spec.to_model(value)
        if key:
            sections.setdefault(section, {})[key] = value
        else:
            top[_SECTIONS[section][0]] = value
    for section, kwargs in sections.items():
        attr, cls = _SECTIONS[section]
        assert cls is not None
        top[attr] = cls(**kwargs)
    scenario = Scenario(**top, airframe_path=airframe_path, source_path=src)
    if check_airframe:  # the files the scenario names beyond the airframe (imported FMUs), now
        problems = [p for check in LOAD_CHECKS for p in check(scenario)]
        if problems:
            raise ScenarioError([f"{label}: {p}" for p in problems])
    return scenario


def load_scenario(
    source: str | Path, overrides: Mapping[str, object] | None = None, *, check_airframe: bool = True
) -> Scenario:
    """Load and validate a scenario.

    source: a bundled scenario name (``"hover"`` -> ``sitl/data/scenarios/hover.toml``) or a path
        to a TOML file (a ``Path``, or a string containing ``/`` or ending in ``.toml``).
    overrides: dotted path -> value, e.g. ``{"seed": 3, "scenario.duration_s": 10.0}``
        (see :func:`apply_overrides`).
    check_airframe: verify that the airframe file exists (tests of bundled scenarios turn it off).
    Raises :class:`ScenarioError` (a ``ValueError``) listing every problem, one per line.
    """
    path = _resolve_source(source)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{path.name}: invalid TOML: {e}"]) from None
    except UnicodeDecodeError as e:
        raise ScenarioError([f"{path.name}: {not_text(e)}"]) from None
    except OSError as e:
        raise ScenarioError([f"{path}: cannot read: {e.strerror or e}"]) from None
    if overrides:
        data = apply_overrides(data, overrides, label=f"{path.name} (override)")
    return scenario_from_dict(data, source_path=path, check_airframe=check_airframe)
