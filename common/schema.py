"""The validation engine: declarative rows (:class:`FieldSpec`) checked by one walker.

Every value from outside (scenario tables, airframe fields, sensor and autopilot settings) is
described by a row -- dotted path, kind, default, allowed :class:`Range` or choices, unit,
description -- and :func:`resolve` walks the rows of a document: unknown keys, wrong types,
out-of-range numbers (non-finite numbers are never in range) and missing required fields are each
reported through the ``err`` callback as one line naming the field, the value and what is allowed,
e.g. ``wind.gust_std_m_s = -1.0 is out of range (allowed 0 <= value <= 30 m/s)``.

This module imports nothing of the project, so the physics packages (``vehicle``, ``powertrain``)
and the autopilot declare their rows with it as well as ``sitl.scenario``, which composes them into
the scenario schema.
"""

from __future__ import annotations

import copy
import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ABSENT",
    "INVALID",
    "KINDS",
    "REQUIRED",
    "Derived",
    "Err",
    "FieldSpec",
    "Mismatch",
    "Range",
    "check_unknown",
    "check_value",
    "describe_rows",
    "fmt_num",
    "fmt_value",
    "is_number",
    "lookup",
    "not_text",
    "resolve",
    "schema_tree",
    "type_name",
]


class _Sentinel:
    def __init__(self, name: str) -> None:
        self._name = name

    def __repr__(self) -> str:
        return self._name


REQUIRED: Any = _Sentinel("REQUIRED")  # FieldSpec.default: the field must be given
ABSENT: Any = _Sentinel("ABSENT")  # key not in the document
INVALID: Any = _Sentinel("INVALID")  # value already reported as an error; skip dependent checks


def fmt_num(x: float) -> str:
    """Render a bound without float noise: 10000.0 -> '10000', 0.01 -> '0.01'."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


def fmt_value(v: object) -> str:
    """Render a value as it would be written in TOML (so the user recognises it)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {fmt_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def type_name(v: object) -> str:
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
        lo = None if self.lo is None else f"{fmt_num(self.lo)} {'<' if self.lo_open else '<='} "
        hi = None if self.hi is None else f" {'<' if self.hi_open else '<='} {fmt_num(self.hi)}"
        if lo and hi:
            text = f"{lo}{var}{hi}"
        elif lo:
            text = f"{var} {'>' if self.lo_open else '>='} {fmt_num(self.lo)}"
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
              section kept as a table (``"sensors"``), checked against its ``items``.
    kind:     key of ``KINDS`` (``str``, ``int``, ``float``, ``bool``, ``vector``, ``number_list``,
              ``vector_array``, ``table``, ``number_table``, ``table_array``).
    default:  ``REQUIRED``, ``None`` (optional, absent -> None), a :class:`Derived`, or a value in
              document form (what you would write in the TOML file).
    range:    one :class:`Range` for a number or for every element of a vector, or one per element.
    choices:  allowed values (for strings).
    norm:     allowed Euclidean norm of a vector.
    check:    extra single-value rule, returns an error fragment or None.
    items:    the rows of each table of a ``table_array``, or of the keys of a ``table`` (which
              keeps the keys given as written: its rows' defaults are not filled in).
    to_model / to_doc: convert between document form and the dataclass field (default identity).
    quantity: written as ``{ value = ..., unit = "<unit>", source = "..." }`` (airframe files): the
              unit must be this row's and a source must be given; ``value`` is checked by ``kind``.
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
    quantity: bool = False

    @property
    def key(self) -> str:
        return self.path.rpartition(".")[2]


Err = Callable[[str], None]


class Mismatch(Exception):
    """Raised by a kind parser: the value is not of the expected type."""

    def __init__(self, expected: str) -> None:
        super().__init__(expected)
        self.expected = expected


def is_number(v: object) -> bool:
    # bool is an int subclass in Python; `true` is never a number in a scenario
    return isinstance(v, int | float) and not isinstance(v, bool)


def _parse_str(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, str):
        raise Mismatch("a string")
    return v


def _parse_int(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    # floats are refused even when integral: an int field (rate, seed) written 1000.5 is a mistake
    if isinstance(v, bool) or not isinstance(v, int):
        raise Mismatch("an integer")
    return v


def _parse_float(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not is_number(v):
        raise Mismatch("a number")
    return float(v)  # type: ignore[arg-type]


def _parse_bool(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, bool):
        raise Mismatch("a boolean (true or false)")
    return v


def _parse_vector(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, list | tuple) or len(v) != spec.size or not all(is_number(x) for x in v):
        raise Mismatch(f"an array of {spec.size} numbers")
    return tuple(float(x) for x in v)


def _parse_number_list(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, list | tuple) or not v or not all(is_number(x) for x in v):
        raise Mismatch("a non-empty array of numbers")
    return tuple(float(x) for x in v)


def _parse_table(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, dict):
        raise Mismatch("a table")
    if not spec.items:
        return copy.deepcopy(v)  # the scenario must not alias the caller's document
    rows = {row.path: row for row in spec.items}
    check_unknown(v, rows, path, err)
    checked = [check_value(rows[key], raw, _join(path, key), err) for key, raw in v.items() if key in rows]
    if len(checked) < len(v) or any(x is INVALID for x in checked):
        return INVALID
    return copy.deepcopy(v)  # as written (document form), now known to be valid


def _parse_vector_array(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, list | tuple):
        raise Mismatch(f"an array of [{spec.size} numbers] arrays")
    row = FieldSpec(spec.path, "vector", range=spec.range, unit=spec.unit, size=spec.size)
    out = [check_value(row, x, f"{path}[{i}]", err) for i, x in enumerate(v)]
    return INVALID if any(x is INVALID for x in out) else tuple(out)


def _parse_number_table(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, dict):
        raise Mismatch("a table of name = number")
    ok = True
    for name, x in v.items():
        if not is_number(x):
            err(f"{path}.{name} = {fmt_value(x)} has the wrong type (expected a number, got {type_name(x)})")
            ok = False
        elif not math.isfinite(x):
            err(f"{path}.{name} = {fmt_value(x)} is out of range (allowed any finite number)")
            ok = False
    return dict(v) if ok else INVALID


def _parse_table_array(v: object, spec: FieldSpec, path: str, err: Err) -> object:
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise Mismatch("an array of tables ([[" + path + "]])")
    items = [resolve(item, spec.items, f"{path}[{i}]", err, {}) for i, item in enumerate(v)]
    if any(x is INVALID for item in items for x in item.values()):
        return INVALID
    return tuple(items)


def _vector_doc(v: tuple[float, ...]) -> list[float]:
    return list(v)


@dataclass(frozen=True)
class _Kind:
    parse: Callable[[object, FieldSpec, str, Err], object]
    to_doc: Callable[[Any], Any] = lambda v: v


# Registry of value kinds (convention 10: a table, not an if-chain).
KINDS: dict[str, _Kind] = {
    "str": _Kind(_parse_str),
    "int": _Kind(_parse_int),
    "float": _Kind(_parse_float),
    "bool": _Kind(_parse_bool),
    "vector": _Kind(_parse_vector, _vector_doc),
    "number_list": _Kind(_parse_number_list, _vector_doc),
    "vector_array": _Kind(_parse_vector_array, lambda v: [list(x) for x in v]),
    "table": _Kind(_parse_table, copy.deepcopy),
    "number_table": _Kind(_parse_number_table, dict),
    "table_array": _Kind(_parse_table_array, lambda v: [dict(x) for x in v]),
}


def schema_tree(fields: Sequence[FieldSpec]) -> dict[str, Any]:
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


def check_unknown(data: Mapping[str, Any], tree: Mapping[str, Any], prefix: str, err: Err) -> None:
    """Report keys not in the schema and sections that are not tables."""
    for key, value in data.items():
        full = _join(prefix, key)
        node = tree.get(key)
        if node is None:
            err(f"unknown field '{full}' ({_known_hint(key, list(tree))})")
        elif isinstance(node, dict):
            if isinstance(value, dict):
                check_unknown(value, node, full, err)
            else:
                err(
                    f"{full} = {fmt_value(value)} has the wrong type (expected a table [{full}], "
                    f"got {type_name(value)})"
                )


def _known_hint(key: str, known: list[str]) -> str:
    """What the user may have meant: all known keys, or the close ones when there are many."""
    if len(known) <= 24:
        return f"known: {', '.join(known)}"
    close = difflib.get_close_matches(key, known, n=3)
    hint = f"did you mean: {', '.join(close)}; " if close else ""
    return f"{hint}{len(known)} known: {', '.join(known[:8])}, ..."


def lookup(data: Mapping[str, Any], path: str) -> Any:
    node: Any = data
    *parents, leaf = path.split(".")
    for p in parents:
        node = node.get(p, ABSENT)
        if node is ABSENT:
            return ABSENT
        if not isinstance(node, dict):
            return INVALID  # the section's type error is already reported
    return node.get(leaf, ABSENT)


def _unwrap_quantity(spec: FieldSpec, raw: object, path: str, err: Err) -> object:
    """The number of ``{ value = ..., unit = "...", source = "..." }``, its unit and source checked."""
    if not isinstance(raw, dict) or "value" not in raw:
        err(f'{path}: expected {{ value = ..., unit = "{spec.unit}", source = "..." }}, got {fmt_value(raw)}')
        return INVALID
    ok = True
    if raw.get("unit") != spec.unit:
        err(f"{path}: unit is {raw.get('unit')!r}, expected {spec.unit!r}")
        ok = False
    if not isinstance(raw.get("source"), str) or not raw["source"].strip():
        err(f"{path}: no source given (every number states where it comes from)")
        ok = False
    extra = sorted(set(raw) - {"value", "unit", "source"})
    if extra:
        err(f"{path}: unknown key(s) {', '.join(extra)} (a quantity has value, unit, source)")
        ok = False
    return raw["value"] if ok else INVALID


def check_value(spec: FieldSpec, raw: object, path: str, err: Err) -> object:
    """Type-check, convert and range-check one value; report and return INVALID on failure."""
    if spec.quantity:
        raw = _unwrap_quantity(spec, raw, path, err)
        if raw is INVALID:
            return INVALID
    try:
        value = KINDS[spec.kind].parse(raw, spec, path, err)
    except Mismatch as m:
        err(
            f"{path} = {fmt_value(raw)} has the wrong type (expected {m.expected}"
            + (f" [{spec.unit}]" if spec.unit else "")
            + f", got {type_name(raw)})"
        )
        return INVALID
    if value is INVALID:
        return INVALID
    ok = True
    # messages quote the value as written (an int 0 in a float field reads "0", not "0.0")
    if spec.choices is not None and value not in spec.choices:
        allowed = " | ".join(fmt_value(c) for c in spec.choices)
        err(f"{path} = {fmt_value(raw)} is not an allowed choice (allowed: {allowed})")
        ok = False
    if spec.range is not None and spec.kind != "vector_array":  # (its parser checks each vector)
        if spec.kind in ("vector", "number_list"):
            ranges = spec.range if isinstance(spec.range, tuple) else (spec.range,) * len(value)  # type: ignore[arg-type]
            for i, (x, r) in enumerate(zip(value, ranges, strict=True)):  # type: ignore[arg-type]
                if not r.contains(x):
                    err(
                        f"{path}[{i}] = {fmt_value(raw[i])} is out of range "  # type: ignore[index]
                        f"(allowed {r.describe(spec.unit)})"
                    )
                    ok = False
        else:
            assert isinstance(spec.range, Range)
            if not spec.range.contains(value):  # type: ignore[arg-type]
                err(f"{path} = {fmt_value(raw)} is out of range (allowed {spec.range.describe(spec.unit)})")
                ok = False
    if spec.norm is not None and ok:
        n = math.sqrt(sum(x * x for x in value))  # type: ignore[union-attr]
        if not spec.norm.contains(n):
            err(
                f"{path} = {fmt_value(raw)} is out of range (|value| = {n:.6g}; "
                f"allowed {spec.norm.describe(spec.unit, var='|value|')})"
            )
            ok = False
    if spec.check is not None and ok:
        problem = spec.check(value)
        if problem:
            err(f"{path} = {fmt_value(raw)} {problem}")
            ok = False
    return value if ok else INVALID


def _default(
    spec: FieldSpec, resolved: Mapping[str, Any], ctx: Mapping[str, Any], path: str, err: Err
) -> object:
    d = spec.default
    if d is REQUIRED:
        err(
            f"missing required field '{path}' ({spec.description}"
            + (f" [{spec.unit}]" if spec.unit else "")
            + ")"
        )
        return INVALID
    if isinstance(d, Derived):
        args = [resolved.get(dep, ctx.get(dep, INVALID)) for dep in d.deps]
        if any(a is INVALID for a in args):
            return INVALID  # a dependency is already reported as wrong
        return d.fn(*args)
    if d is None:
        return None
    # defaults are written in document form and go through the same parser (list -> tuple, int ->
    # float), so a scenario built from defaults is indistinguishable from one that spells them out
    return KINDS[spec.kind].parse(copy.deepcopy(d), spec, path, err)


def resolve(
    data: Mapping[str, Any], fields: Sequence[FieldSpec], prefix: str, err: Err, ctx: Mapping[str, Any]
) -> dict[str, Any]:
    """Validate ``data`` against ``fields``; return {field path: value in document form}.

    Fields are resolved in table order, so a :class:`Derived` default may use earlier fields.
    """
    check_unknown(data, schema_tree(fields), prefix, err)
    resolved: dict[str, Any] = {}
    for spec in fields:
        full = _join(prefix, spec.path)
        raw = lookup(data, spec.path)
        if raw is INVALID:
            resolved[spec.path] = INVALID
        elif raw is ABSENT:
            resolved[spec.path] = _default(spec, resolved, ctx, full, err)
        else:
            resolved[spec.path] = check_value(spec, raw, full, err)
    return resolved


def describe_rows(rows: Sequence[FieldSpec]) -> str:
    """Rows as a plain-text table: path, kind, unit, default, what is allowed, description."""
    out = []
    for s in rows:
        if s.default is REQUIRED:
            default = "required"
        elif isinstance(s.default, Derived):
            default = f"from {s.default.text}"
        elif s.default is None:
            default = "absent"
        else:
            default = fmt_value(s.default)
        if s.choices:
            allowed = " | ".join(fmt_value(c) for c in s.choices)
        elif isinstance(s.range, tuple):
            allowed = ", ".join(r.describe() for r in s.range)
        elif s.range is not None:
            allowed = s.range.describe()
        elif s.norm is not None:
            allowed = s.norm.describe(var="|value|")
        else:
            allowed = ""
        out.append(f"{s.path:28} {s.kind:12} {s.unit:5} {default:22} {allowed:40} {s.description}")
        if s.kind == "table" and s.items:
            out.extend("  " + line for line in describe_rows(
                [FieldSpec(f"{s.path}.{r.path}", r.kind, r.default, r.range, r.choices, r.unit,
                           r.description, r.size, r.norm) for r in s.items]
            ).split("\n"))  # fmt: skip
    return "\n".join(out)


def not_text(exc: UnicodeDecodeError) -> str:
    """One line for a file that is not UTF-8 text (binary, another encoding)."""
    return f"cannot read: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
