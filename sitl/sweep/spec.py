"""The sweep file: schema, validation, and the :class:`SweepSpec` it becomes.

A sweep file is TOML::

    [sweep]
    scenario = "endurance"          # bundled name or path (relative to this file); required
    name = "payload_capacity"       # default: the file stem
    out = "results"                 # output folder, relative to this file (default: <stem>_results)

    [set]                           # fixed overrides of the base scenario, exactly as --set takes them
    "scenario.duration_s" = 1800

    [vary]                          # full factorial: every combination of these
    "payload.mass_kg" = [0.0, 0.5, 1.0]                        # a list of values
    "wind.velocity_ned_m_s[0]" = { start = 0, stop = 10, num = 3 }   # a grid, both ends included
    "airframe.battery.cell_capacity" = [3.0, 5.1]             # a number of the airframe file [its unit]

    [sample]                        # a seeded Latin hypercube of n points, crossed with [vary]
    n = 20
    seed = 1
    fields = { "wind.gust_std_m_s" = { lo = 0.0, hi = 2.0 } }

    [requirements]                  # as `sitl endurance --require-*` (absent: reported, not gated)
    flight_time_min = 12.0
    landing_soc_pct = 20.0
    min_voltage_v = 10.5
    max_impact_m_s = 2.0            # no crash (default 2.0)

    [outputs]
    table = "results.parquet"       # in the output folder
    x = "payload.mass_kg"           # the two fields of the figures (default: the first two varied)
    y = "airframe.battery.cell_capacity"

Fields: any dotted scenario field ``--set`` takes (``payload.mass_kg``, ``params.MPC_XY_VEL_MAX``),
an element of a vector field (``wind.velocity_ned_m_s[0]``), or ``airframe.<section>.<key>``, a
scalar quantity of the scenario's airframe file (``airframe.battery.cell_capacity`` [Ah]) that the
case flies in a copy of the airframe with that value. Every value is checked against the scenario
and airframe validators before anything runs: :class:`SweepError` with
one line naming the field (:func:`read_sweep` the form, :func:`sitl.sweep.cases.load_sweep` also
every value).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sitl.requirements import DEFAULT_MAX_IMPACT_M_S
from sitl.scenario import ScenarioError, load_scenario
from vehicle.airframe import AirframeError

__all__ = [
    "AIRFRAME_PREFIX", "REQUIREMENT_KEYS", "SampleAxis", "SweepError", "SweepSpec", "read_sweep",
    "split_field",
]  # fmt: skip

AIRFRAME_PREFIX = "airframe."
# [requirements] keys -> sitl.requirements.standard_requirements keywords (the same names)
REQUIREMENT_KEYS = ("flight_time_min", "landing_soc_pct", "min_voltage_v", "max_impact_m_s")
MAX_CASES = 1_000_000  # a sweep file that expands past this is a typo, not a study

_TABLES = {
    "sweep": {"scenario", "name", "out", "command"},
    "set": None,  # any scenario field
    "vary": None,
    "sample": {"n", "seed", "fields"},
    "requirements": set(REQUIREMENT_KEYS),
    "outputs": {"table", "x", "y"},
}
_ELEMENT = re.compile(r"^(?P<base>[A-Za-z0-9_.]+)\[(?P<index>\d+)\]$")


class SweepError(ValueError):
    """A sweep file that cannot run, in one line (file, field, what is wrong)."""


@dataclass(frozen=True)
class SampleAxis:
    """One field of the Latin hypercube: uniform on [lo, hi]."""

    field: str
    lo: float
    hi: float


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    name: str
    path: Path  # the sweep file
    scenario: str  # bundled name, or an absolute path
    fixed: dict[str, Any]  # [set]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]  # [vary]: (field, values) in file order
    sample_n: int
    sample_seed: int
    sample_axes: tuple[SampleAxis, ...]
    requirements: dict[str, float | None]
    out_dir: Path
    table_name: str
    plot_x: str | None
    plot_y: str | None
    command: str = "endurance"
    base_vectors: dict[str, list[float]] = field(default_factory=dict)  # vector fields with an element varied

    @property
    def fields(self) -> list[str]:
        """Every varied field: the [vary] axes, then the sampled ones."""
        return [f for f, _ in self.axes] + [a.field for a in self.sample_axes]

    @property
    def n_cases(self) -> int:
        """How many cases the sweep expands to."""
        n = max(self.sample_n, 1) if self.sample_axes else 1
        for _, values in self.axes:
            n *= len(values)
        return n

    @property
    def table_path(self) -> Path:
        """Where the Parquet table goes."""
        return self.out_dir / self.table_name


def _fail(label: str, where: str, what: str) -> SweepError:
    return SweepError(f"{label}: {where}: {what}")


def _number(label: str, where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(label, where, f"{v!r} is not a finite number")
    return float(v)


def _grid(label: str, where: str, raw: dict[str, Any]) -> tuple[Any, ...]:
    unknown = set(raw) - {"start", "stop", "num"}
    if unknown or not {"start", "stop", "num"} <= set(raw):
        raise _fail(label, where, "a grid is { start = A, stop = B, num = N } (both ends included)")
    start, stop = _number(label, f"{where}.start", raw["start"]), _number(label, f"{where}.stop", raw["stop"])
    num = raw["num"]
    if isinstance(num, bool) or not isinstance(num, int):
        raise _fail(label, f"{where}.num", f"{num!r} is not an integer")
    if num < 1:
        raise _fail(label, f"{where}.num", f"empty range: num = {num} (allowed num >= 1)")
    if num == 1:
        if start != stop:
            raise _fail(label, where, f"num = 1 needs start = stop (got {start:g} .. {stop:g})")
        return (start,)
    if start == stop:
        raise _fail(label, where, f"empty range: start = stop = {start:g} with num = {num}")
    step = (stop - start) / (num - 1)
    # rounded so that the values read as written (0.1 * 3 is not 0.30000000000000004)
    return tuple(float(f"{start + k * step:.12g}") for k in range(num))


def _axis_values(label: str, name: str, raw: Any) -> tuple[Any, ...]:
    where = f'vary."{name}"'
    if isinstance(raw, list):
        if not raw:
            raise _fail(label, where, "empty list (give at least one value)")
        if len({repr(v) for v in raw}) != len(raw):
            raise _fail(label, where, "a value is listed twice")
        return tuple(raw)
    if isinstance(raw, dict):
        return _grid(label, where, raw)
    raise _fail(label, where, f"expected a list of values or {{ start, stop, num }}, got {raw!r}")


def _resolve_scenario(label: str, base: Path, source: Any) -> str:
    if not isinstance(source, str) or not source.strip():
        raise _fail(label, "sweep.scenario", "required: a bundled scenario name or a path to a .toml")
    if "/" in source or source.endswith(".toml"):
        p = Path(source).expanduser()
        return str(p if p.is_absolute() else (base / p).resolve())
    return source


def _check_tables(label: str, data: dict[str, Any]) -> None:
    for key, value in data.items():
        if key not in _TABLES:
            raise _fail(label, key, f"unknown table (allowed: {', '.join(_TABLES)})")
        if not isinstance(value, dict):
            raise _fail(label, key, "must be a table")
        allowed = _TABLES[key]
        if allowed is None:
            continue
        for k in value:
            if k not in allowed:
                raise _fail(label, f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _requirements(label: str, raw: dict[str, Any]) -> dict[str, float | None]:
    out: dict[str, float | None] = {k: None for k in REQUIREMENT_KEYS}
    out["max_impact_m_s"] = DEFAULT_MAX_IMPACT_M_S
    for k, v in raw.items():
        x = _number(label, f"requirements.{k}", v)
        if x < 0.0:
            raise _fail(label, f"requirements.{k}", f"{x:g} is out of range (allowed value >= 0)")
        out[k] = x
    return out


def split_field(name: str) -> tuple[str, int | None]:
    """A varied field's vector and element: ``"wind.velocity_ned_m_s[0]"`` -> ``("wind.velocity_ned_m_s",
    0)``; a plain field -> ``(name, None)``."""
    m = _ELEMENT.match(name)
    if m:
        return m.group("base"), int(m.group("index"))
    return name, None


def read_sweep(path: str | Path, out: str | Path | None = None) -> SweepSpec:
    """Read a sweep file and check its form (``out`` overrides ``[sweep] out``); raises :class:`SweepError`.

    The values of the varied fields are checked by :func:`sitl.sweep.cases.load_sweep` (the public
    entry: this, then every value through the scenario and airframe validators).
    """
    p = Path(path)
    label = p.name
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{label}: invalid TOML: {exc}") from None
    _check_tables(label, data)
    sw = data.get("sweep", {})
    base = p.resolve().parent
    scenario = _resolve_scenario(label, base, sw.get("scenario"))
    command = sw.get("command", "endurance")
    if command != "endurance":
        raise _fail(label, "sweep.command", f"{command!r} is not a sweep command (allowed: endurance)")
    name = sw.get("name", p.stem)
    if not isinstance(name, str) or not name:
        raise _fail(label, "sweep.name", "must be a non-empty string")
    out_dir = Path(out) if out is not None else base / str(sw.get("out", f"{p.stem}_results"))
    fixed = dict(data.get("set", {}))
    for k in fixed:
        if k.startswith(AIRFRAME_PREFIX) or split_field(k)[1] is not None:
            raise _fail(
                label, f'set."{k}"', "[set] takes scenario fields only (vary airframe numbers in [vary])"
            )
    try:
        base_doc = load_scenario(scenario, fixed).to_dict()
    except (ScenarioError, AirframeError) as exc:
        raise SweepError(f"{label}: sweep.scenario / [set]: {str(exc).strip().splitlines()[0]}") from None

    axes = tuple((str(k), _axis_values(label, str(k), v)) for k, v in data.get("vary", {}).items())
    sample = data.get("sample", {})
    sample_axes: list[SampleAxis] = []
    sample_n, sample_seed = 0, 0
    if sample:
        n, seed = sample.get("n"), sample.get("seed", 0)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise _fail(label, "sample.n", f"{n!r}: the number of points must be an integer >= 1")
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
            raise _fail(label, "sample.seed", f"{seed!r} is out of range (allowed 0 <= seed < 2^32)")
        fields = sample.get("fields")
        if not isinstance(fields, dict) or not fields:
            raise _fail(label, "sample.fields", 'empty: give { "FIELD" = { lo = A, hi = B } }')
        for k, v in fields.items():
            where = f'sample.fields."{k}"'
            if not isinstance(v, dict) or set(v) != {"lo", "hi"}:
                raise _fail(label, where, "expected { lo = A, hi = B }")
            lo, hi = _number(label, f"{where}.lo", v["lo"]), _number(label, f"{where}.hi", v["hi"])
            if not lo < hi:
                raise _fail(label, where, f"empty range: lo = {lo:g} is not below hi = {hi:g}")
            sample_axes.append(SampleAxis(str(k), lo, hi))
        sample_n, sample_seed = n, seed
    names = [f for f, _ in axes] + [a.field for a in sample_axes]
    if not names:
        raise _fail(label, "vary", "nothing to vary: give [vary] fields or a [sample] table")
    dup = {f for f in names if names.count(f) > 1}
    if dup:
        raise _fail(label, f'"{sorted(dup)[0]}"', "is varied twice ([vary] and [sample])")

    base_vectors: dict[str, list[float]] = {}
    for f in names:
        vec, index = split_field(f)
        if index is None:
            continue
        section, _, key = vec.partition(".")
        current = base_doc.get(section, {}).get(key) if key else None
        if not isinstance(current, list):
            raise _fail(label, f'"{f}"', f"{vec} is not a vector field of the scenario")
        if index >= len(current):
            raise _fail(label, f'"{f}"', f"index {index} is out of range ({vec} has {len(current)} elements)")
        base_vectors[vec] = [float(c) for c in current]

    outputs = data.get("outputs", {})
    table = outputs.get("table", "results.parquet")
    if not isinstance(table, str) or not table.endswith(".parquet"):
        raise _fail(label, "outputs.table", f"{table!r} must be a file name ending in .parquet")
    plot_x = outputs.get("x", names[0])
    plot_y = outputs.get("y", names[1] if len(names) > 1 else None)
    for key, f in (("x", plot_x), ("y", plot_y)):
        if f is not None and f not in names:
            raise _fail(label, f"outputs.{key}", f"{f!r} is not a varied field (varied: {', '.join(names)})")

    spec = SweepSpec(
        name=name,
        path=p,
        scenario=scenario,
        fixed=fixed,
        axes=axes,
        sample_n=sample_n,
        sample_seed=sample_seed,
        sample_axes=tuple(sample_axes),
        requirements=_requirements(label, data.get("requirements", {})),
        out_dir=out_dir,
        table_name=table,
        plot_x=plot_x,
        plot_y=plot_y,
        command=command,
        base_vectors=base_vectors,
    )
    if spec.n_cases > MAX_CASES:
        raise _fail(label, "vary", f"{spec.n_cases} cases (allowed at most {MAX_CASES})")
    return spec
