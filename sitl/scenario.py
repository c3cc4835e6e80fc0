"""Scenario files: loading and strict validation of scenario TOML into frozen dataclasses.

A scenario says *what to simulate*: which airframe, at which fidelity level (the paper's Table 1),
for how long, from which initial state, in which wind, with which open-loop motor input, and how
to log. Everything is SI; the units of every field are in the schema table below (``SCHEMA``).

Validation is declarative: ``SCHEMA`` is one table of :class:`FieldSpec` rows (dotted path, kind,
default, allowed range or choices, unit, description) and one engine walks it for every section.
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
``resolve_airframe(airframe, base_dir=None) -> Path``
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = [
    "FIDELITY_DEFAULTS",
    "OVERRIDE_ALIASES",
    "SCHEMA",
    "ClockConfig",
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
# Schema mechanism
# --------------------------------------------------------------------------------------------


class _Sentinel:
    def __init__(self, name: str) -> None:
        self._name = name

    def __repr__(self) -> str:
        return self._name


REQUIRED: Any = _Sentinel("REQUIRED")  # FieldSpec.default: the field must be given
_ABSENT: Any = _Sentinel("ABSENT")  # key not in the document
_INVALID: Any = _Sentinel("INVALID")  # value already reported as an error; skip dependent checks


def _fmt_num(x: float) -> str:
    """Render a bound without float noise: 10000.0 -> '10000', 0.01 -> '0.01'."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


def _fmt_value(v: object) -> str:
    """Render a value as it would be written in TOML (so the user recognises it)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_fmt_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def _type_name(v: object) -> str:
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a float",
        str: "a string",
        list: "an array",
        dict: "a table",
    }
    return names.get(type(v), type(v).__name__)


@dataclass(frozen=True)
class Range:
    """Allowed interval of a number; ``None`` bound = unbounded; ``*_open`` = strict inequality.

    Non-finite numbers (nan, inf) are never in range.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    note: str = ""  # why the bound is what it is, appended to the message

    def contains(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi):
            return False
        return True

    def describe(self, unit: str = "", var: str = "value") -> str:
        """E.g. ``0 <= value <= 30 m/s`` or ``value > 0 s``."""
        lo = None if self.lo is None else f"{_fmt_num(self.lo)} {'<' if self.lo_open else '<='} "
        hi = None if self.hi is None else f" {'<' if self.hi_open else '<='} {_fmt_num(self.hi)}"
        if lo and hi:
            text = f"{lo}{var}{hi}"
        elif lo:
            text = f"{var} {'>' if self.lo_open else '>='} {_fmt_num(self.lo)}"
        elif hi:
            text = f"{var}{hi}"
        else:
            text = "any finite number"
        if unit:
            text += f" {unit}"
        if self.note:
            text += f"; {self.note}"
        return text


@dataclass(frozen=True)
class Derived:
    """A default computed from other, already resolved fields (or ``$stem``, the file stem).

    ``fn`` receives the dependency values in the order of ``deps``; ``text`` documents it.
    """

    deps: tuple[str, ...]
    fn: Callable[..., object]
    text: str


@dataclass(frozen=True)
class FieldSpec:
    """One row of the schema table.

    path:     dotted path in the document (``"wind.gust_std_m_s"``); a path without a dot is a whole
              section passed through as a table (``"sensors"``).
    kind:     key of ``_KINDS`` (``str``, ``int``, ``float``, ``bool``, ``vector``, ``table``,
              ``number_table``, ``table_array``).
    default:  ``REQUIRED``, ``None`` (optional, absent -> None), a :class:`Derived`, or a value in
              document form (what you would write in the TOML file).
    range:    one :class:`Range` for a number or for every element of a vector, or one per element.
    choices:  allowed values (for strings).
    norm:     allowed Euclidean norm of a vector.
    check:    extra single-value rule, returns an error fragment or None.
    items:    the schema of each table of a ``table_array``.
    to_model / to_doc: convert between document form and the dataclass field (default identity).
    """

    path: str
    kind: str
    default: object = REQUIRED
    range: Range | tuple[Range, ...] | None = None
    choices: tuple[object, ...] | None = None
    unit: str = ""
    description: str = ""
    size: int = 0
    norm: Range | None = None
    check: Callable[[Any], str | None] | None = None
    items: tuple[FieldSpec, ...] = ()
    to_model: Callable[[Any], Any] | None = None
    to_doc: Callable[[Any], Any] | None = None

    @property
    def key(self) -> str:
        return self.path.rpartition(".")[2]


_Err = Callable[[str], None]


class _Mismatch(Exception):
    """Raised by a kind parser: the value is not of the expected type."""

    def __init__(self, expected: str) -> None:
        super().__init__(expected)
        self.expected = expected


def _is_number(v: object) -> bool:
    # bool is an int subclass in Python; `true` is never a number in a scenario
    return isinstance(v, int | float) and not isinstance(v, bool)


def _parse_str(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, str):
        raise _Mismatch("a string")
    return v


def _parse_int(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    # floats are refused even when integral: an int field (rate, seed) written 1000.5 is a mistake
    if isinstance(v, bool) or not isinstance(v, int):
        raise _Mismatch("an integer")
    return v


def _parse_float(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not _is_number(v):
        raise _Mismatch("a number")
    return float(v)  # type: ignore[arg-type]


def _parse_bool(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, bool):
        raise _Mismatch("a boolean (true or false)")
    return v


def _parse_vector(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, list | tuple) or len(v) != spec.size or not all(_is_number(x) for x in v):
        raise _Mismatch(f"an array of {spec.size} numbers")
    return tuple(float(x) for x in v)


def _parse_table(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, dict):
        raise _Mismatch("a table")
    return copy.deepcopy(v)  # the scenario must not alias the caller's document


def _parse_number_table(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, dict):
        raise _Mismatch("a table of name = number")
    ok = True
    for name, x in v.items():
        if not _is_number(x):
            err(
                f"{path}.{name} = {_fmt_value(x)} has the wrong type (expected a number, got {_type_name(x)})"
            )
            ok = False
        elif not math.isfinite(x):
            err(f"{path}.{name} = {_fmt_value(x)} is out of range (allowed any finite number)")
            ok = False
    return dict(v) if ok else _INVALID


def _parse_table_array(v: object, spec: FieldSpec, path: str, err: _Err) -> object:
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise _Mismatch("an array of tables ([[" + path + "]])")
    items = [_resolve(item, spec.items, f"{path}[{i}]", err, {}) for i, item in enumerate(v)]
    if any(x is _INVALID for item in items for x in item.values()):
        return _INVALID
    return tuple(items)


def _vector_doc(v: tuple[float, ...]) -> list[float]:
    return list(v)


@dataclass(frozen=True)
class _Kind:
    parse: Callable[[object, FieldSpec, str, _Err], object]
    to_doc: Callable[[Any], Any] = lambda v: v


# Registry of value kinds (convention 10: a table, not an if-chain).
_KINDS: dict[str, _Kind] = {
    "str": _Kind(_parse_str),
    "int": _Kind(_parse_int),
    "float": _Kind(_parse_float),
    "bool": _Kind(_parse_bool),
    "vector": _Kind(_parse_vector, _vector_doc),
    "table": _Kind(_parse_table, copy.deepcopy),
    "number_table": _Kind(_parse_number_table, dict),
    "table_array": _Kind(_parse_table_array, lambda v: [dict(x) for x in v]),
}


def _schema_tree(fields: Sequence[FieldSpec]) -> dict[str, Any]:
    """Nested dict of the expected keys: section -> key -> FieldSpec (leaf)."""
    tree: dict[str, Any] = {}
    for spec in fields:
        node = tree
        *parents, leaf = spec.path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = spec
    return tree


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _check_unknown(data: Mapping[str, Any], tree: Mapping[str, Any], prefix: str, err: _Err) -> None:
    """Report keys not in the schema and sections that are not tables."""
    for key, value in data.items():
        full = _join(prefix, key)
        node = tree.get(key)
        if node is None:
            err(f"unknown field '{full}' (known: {', '.join(tree)})")
        elif isinstance(node, dict):
            if isinstance(value, dict):
                _check_unknown(value, node, full, err)
            else:
                err(
                    f"{full} = {_fmt_value(value)} has the wrong type (expected a table [{full}], "
                    f"got {_type_name(value)})"
                )


def _lookup(data: Mapping[str, Any], path: str) -> Any:
    node: Any = data
    *parents, leaf = path.split(".")
    for p in parents:
        node = node.get(p, _ABSENT)
        if node is _ABSENT:
            return _ABSENT
        if not isinstance(node, dict):
            return _INVALID  # the section's type error is already reported
    return node.get(leaf, _ABSENT)


def _check_value(spec: FieldSpec, raw: object, path: str, err: _Err) -> object:
    """Type-check, convert and range-check one value; report and return _INVALID on failure."""
    try:
        value = _KINDS[spec.kind].parse(raw, spec, path, err)
    except _Mismatch as m:
        err(
            f"{path} = {_fmt_value(raw)} has the wrong type (expected {m.expected}"
            + (f" [{spec.unit}]" if spec.unit else "")
            + f", got {_type_name(raw)})"
        )
        return _INVALID
    if value is _INVALID:
        return _INVALID
    ok = True
    # messages quote the value as written (an int 0 in a float field reads "0", not "0.0")
    if spec.choices is not None and value not in spec.choices:
        allowed = " | ".join(_fmt_value(c) for c in spec.choices)
        err(f"{path} = {_fmt_value(raw)} is not an allowed choice (allowed: {allowed})")
        ok = False
    if spec.range is not None:
        if spec.kind == "vector":
            ranges = spec.range if isinstance(spec.range, tuple) else (spec.range,) * spec.size
            for i, (x, r) in enumerate(zip(value, ranges, strict=True)):  # type: ignore[arg-type]
                if not r.contains(x):
                    err(
                        f"{path}[{i}] = {_fmt_value(raw[i])} is out of range "  # type: ignore[index]
                        f"(allowed {r.describe(spec.unit)})"
                    )
                    ok = False
        else:
            assert isinstance(spec.range, Range)
            if not spec.range.contains(value):  # type: ignore[arg-type]
                err(f"{path} = {_fmt_value(raw)} is out of range (allowed {spec.range.describe(spec.unit)})")
                ok = False
    if spec.norm is not None and ok:
        n = math.sqrt(sum(x * x for x in value))  # type: ignore[union-attr]
        if not spec.norm.contains(n):
            err(
                f"{path} = {_fmt_value(raw)} is out of range (|value| = {n:.6g}; "
                f"allowed {spec.norm.describe(spec.unit, var='|value|')})"
            )
            ok = False
    if spec.check is not None and ok:
        problem = spec.check(value)
        if problem:
            err(f"{path} = {_fmt_value(raw)} {problem}")
            ok = False
    return value if ok else _INVALID


def _default(
    spec: FieldSpec, resolved: Mapping[str, Any], ctx: Mapping[str, Any], path: str, err: _Err
) -> object:
    d = spec.default
    if d is REQUIRED:
        err(
            f"missing required field '{path}' ({spec.description}"
            + (f" [{spec.unit}]" if spec.unit else "")
            + ")"
        )
        return _INVALID
    if isinstance(d, Derived):
        args = [resolved.get(dep, ctx.get(dep, _INVALID)) for dep in d.deps]
        if any(a is _INVALID for a in args):
            return _INVALID  # a dependency is already reported as wrong
        return d.fn(*args)
    if d is None:
        return None
    # defaults are written in document form and go through the same parser (list -> tuple, int ->
    # float), so a scenario built from defaults is indistinguishable from one that spells them out
    return _KINDS[spec.kind].parse(copy.deepcopy(d), spec, path, err)


def _resolve(
    data: Mapping[str, Any], fields: Sequence[FieldSpec], prefix: str, err: _Err, ctx: Mapping[str, Any]
) -> dict[str, Any]:
    """Validate ``data`` against ``fields``; return {field path: value in document form}.

    Fields are resolved in table order, so a :class:`Derived` default may use earlier fields.
    """
    _check_unknown(data, _schema_tree(fields), prefix, err)
    resolved: dict[str, Any] = {}
    for spec in fields:
        full = _join(prefix, spec.path)
        raw = _lookup(data, spec.path)
        if raw is _INVALID:
            resolved[spec.path] = _INVALID
        elif raw is _ABSENT:
            resolved[spec.path] = _default(spec, resolved, ctx, full, err)
        else:
            resolved[spec.path] = _check_value(spec, raw, full, err)
    return resolved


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
    # pass-through sections (validated by their own modules)
    FieldSpec("sensors", "table", {}, description="sensor configuration (validated by vehicle.sensors)"),
    # [log]
    FieldSpec("log.rate_hz", "float", 50.0, Range(1.0, 1000.0), unit="Hz", description="logging rate"),
    FieldSpec("log.path", "str", None, description="log file path; absent = no file"),
    FieldSpec("autopilot", "table", {}, description="autopilot configuration (validated by sitl.autopilot)"),
    FieldSpec("params", "number_table", {}, description="autopilot parameters, name = number"),
)

_SPECS_BY_PATH: dict[str, FieldSpec] = {s.path: s for s in SCHEMA}


# Rules relating two or more fields. Each gets the resolved document-form values and an error
# callback; values already reported wrong are _INVALID and the rule skips them.
def _rule_release_after_attach(r: Mapping[str, Any], err: _Err) -> None:
    attach, release = r["payload.attach_s"], r["payload.release_s"]
    if _INVALID not in (attach, release) and release is not None and not release > attach:
        err(
            f"payload.release_s = {_fmt_value(release)} is out of range "
            f"(allowed value > payload.attach_s = {_fmt_value(attach)} s)"
        )


def _rule_schedule(r: Mapping[str, Any], err: _Err) -> None:
    mode, schedule = r["input.mode"], r["input.schedule"]
    if _INVALID in (mode, schedule):
        return
    if mode == "schedule" and not schedule:
        err('input.mode = "schedule" needs at least one [[input.schedule]] table (t_s, throttle)')
    if mode != "schedule" and schedule:
        err(f'input.schedule is given but input.mode = {_fmt_value(mode)} (set input.mode = "schedule")')
    # compare the integer µs that the simulation will use, so two times that round together collide
    for i in range(1, len(schedule)):
        t, prev = schedule[i]["t_s"], schedule[i - 1]["t_s"]
        if round(t * US_PER_S) <= round(prev * US_PER_S):
            err(
                f"input.schedule[{i}].t_s = {_fmt_value(t)} is not strictly increasing "
                f"(allowed value > input.schedule[{i - 1}].t_s = {_fmt_value(prev)} s)"
            )


def _rule_on_ground(r: Mapping[str, Any], err: _Err) -> None:
    pos, on_ground = r["initial.position_ned_m"], r["initial.on_ground"]
    if _INVALID not in (pos, on_ground) and on_ground and pos[2] != 0.0:
        err(
            f"initial.on_ground = true but initial.position_ned_m[2] = {_fmt_value(pos[2])} "
            "(on the ground means z = 0 m; set on_ground = false to start in the air)"
        )


_RULES: tuple[Callable[[Mapping[str, Any], _Err], None], ...] = (
    _rule_release_after_attach,
    _rule_schedule,
    _rule_on_ground,
)


def describe_schema() -> str:
    """The schema as a plain-text table (for ``sitl check --help`` or docs)."""
    rows = []
    for s in SCHEMA:
        if s.default is REQUIRED:
            default = "required"
        elif isinstance(s.default, Derived):
            default = f"from {s.default.text}"
        elif s.default is None:
            default = "absent"
        else:
            default = _fmt_value(s.default)
        if s.choices:
            allowed = " | ".join(_fmt_value(c) for c in s.choices)
        elif isinstance(s.range, tuple):
            allowed = ", ".join(r.describe() for r in s.range)
        elif s.range is not None:
            allowed = s.range.describe()
        elif s.norm is not None:
            allowed = s.norm.describe(var="|value|")
        else:
            allowed = ""
        rows.append(f"{s.path:28} {s.kind:12} {s.unit:5} {default:22} {allowed:40} {s.description}")
    return "\n".join(rows)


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
class LogConfig:
    """[log]: rate [Hz] and optional file path."""

    rate_hz: float  # [Hz]
    path: str | None


# section of the document -> (attribute of Scenario, dataclass; None = the value itself)
_SECTIONS: dict[str, tuple[str, type | None]] = {
    "scenario": ("meta", ScenarioMeta),
    "powertrain": ("powertrain", PowertrainChoice),
    "clock": ("clock", ClockConfig),
    "initial": ("initial", InitialState),
    "payload": ("payload", PayloadConfig),
    "wind": ("wind", WindConfig),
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
    airframe_path: Path  # resolved airframe TOML (exists unless loaded with check_airframe=False)
    source_path: Path | None = field(default=None, compare=False)  # None when built from a dict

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
            value = (spec.to_doc or _KINDS[spec.kind].to_doc)(value)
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
        except (OSError, tomllib.TOMLDecodeError) as e:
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


_UNCHECKED: Any = _Sentinel("UNCHECKED")  # an override into a pass-through table: any value


def _override_spec(path: str) -> FieldSpec | None:
    """The schema row an override path targets; pass-through sections accept any sub-key
    (``params.<name>`` must still be a number)."""
    if path in _SPECS_BY_PATH:
        return _SPECS_BY_PATH[path]
    section, dot, _ = path.partition(".")
    spec = _SPECS_BY_PATH.get(section)
    if spec is None or not dot:
        return None
    if spec.kind == "number_table":
        return FieldSpec(path, "float", range=Range(), description=spec.description)
    if spec.kind == "table":
        return _UNCHECKED
    return None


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
            close = difflib.get_close_matches(path, list(_SPECS_BY_PATH) + list(OVERRIDE_ALIASES), n=3)
            hint = f"did you mean: {', '.join(close)}" if close else f"known: {', '.join(_SPECS_BY_PATH)}"
            err(f"unknown field '{path}' ({hint})")
            continue
        if spec is not _UNCHECKED:
            if isinstance(value, str) and spec.kind != "str":
                value = _parse_literal(value)
            if _check_value(spec, value, path, err) is _INVALID:
                continue
        _set_path(doc, path, copy.deepcopy(value))
    if errors:
        raise ScenarioError(errors)
    return doc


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
        raise ScenarioError([f"{label}: a scenario must be a table, got {_type_name(data)}"])
    ctx = {"$stem": src.stem if src else "scenario"}
    resolved = _resolve(data, SCHEMA, "", err, ctx)
    for rule in _RULES:
        rule(resolved, err)

    airframe = resolved["scenario.airframe"]
    airframe_path = Path()
    if airframe is not _INVALID:
        airframe_path = resolve_airframe(airframe, src.parent if src else None)
        problem = _airframe_problem(airframe, airframe_path) if check_airframe else None
        if problem:
            err(f"scenario.airframe = {_fmt_value(airframe)} {problem}")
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
    return Scenario(**top, airframe_path=airframe_path, source_path=src)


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
    except OSError as e:
        raise ScenarioError([f"{path}: cannot read: {e.strerror or e}"]) from None
    if overrides:
        data = apply_overrides(data, overrides, label=f"{path.name} (override)")
    return scenario_from_dict(data, source_path=path, check_airframe=check_airframe)
