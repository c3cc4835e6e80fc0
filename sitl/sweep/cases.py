"""The cases of a sweep: grids and a seeded Latin hypercube, each case keyed by a hash of its inputs.

A case is a mapping field -> value (the sweep's varied fields). :func:`case_scenario` turns it into
a validated :class:`~sitl.scenario.Scenario` through the public loader (``load_scenario(path,
overrides)``), on the machine that flies it, from :class:`CaseFiles` (the base scenario's and its
airframe's text), so a worker on another machine needs no file of the sweep. A varied airframe
number (``airframe.battery.cell_capacity``) is written into a copy of the airframe file, in a
temporary folder of the process, and the case's ``scenario.airframe`` points at that copy.

The case id (:func:`case_id`) is a hash of everything a result depends on: the base scenario and
airframe texts, the fixed ``[set]`` overrides, the case's values and the command. Requirements are
not in it (they are evaluated from the stored figures), nor the simulator's code: after changing
the code, start a fresh output folder.
"""

from __future__ import annotations

import atexit
import copy
import difflib
import hashlib
import itertools
import json
import shutil
import tempfile
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from sitl.scenario import Scenario, ScenarioError, load_scenario
from sitl.sweep.spec import AIRFRAME_PREFIX, SweepError, SweepSpec, read_sweep, split_field
from vehicle.airframe import AirframeError, load_airframe

__all__ = [
    "Case", "CaseFiles", "build_cases", "case_files", "case_id", "case_scenario", "check_values",
    "latin_hypercube", "load_sweep",
]  # fmt: skip

CASE_KEY_VERSION = 1


@dataclass(frozen=True)
class CaseFiles:
    """What a worker needs to build any case: the base scenario and airframe as text."""

    scenario_stem: str
    scenario_text: str
    airframe_text: str
    fixed: dict[str, Any]
    base_vectors: dict[str, list[float]]
    command: str


@dataclass(frozen=True)
class Case:
    """One case: its position in the sweep, its id and its values (field -> value)."""

    index: int
    id: str
    values: dict[str, Any]


_FILES_CACHE: dict[tuple[str, str], CaseFiles] = {}  # the files are read once per process


def case_files(spec: SweepSpec) -> CaseFiles:
    """The :class:`CaseFiles` of a sweep (read once per base scenario and [set])."""
    key = (spec.scenario, _canonical({"set": spec.fixed, "vec": spec.base_vectors, "cmd": spec.command}))
    if key not in _FILES_CACHE:
        base = load_scenario(spec.scenario, spec.fixed)
        src = base.source_path
        assert src is not None
        _FILES_CACHE[key] = CaseFiles(
            scenario_stem=src.stem,
            scenario_text=src.read_text(encoding="utf-8"),
            airframe_text=Path(base.airframe_path).read_text(encoding="utf-8"),
            fixed=dict(spec.fixed),
            base_vectors={k: list(v) for k, v in spec.base_vectors.items()},
            command=spec.command,
        )
    return _FILES_CACHE[key]


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points of a Latin hypercube in ``[0, 1)^d`` (one point per stratum of every axis), seeded."""
    rng = np.random.default_rng(seed)
    u = np.empty((n, d))
    for j in range(d):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return u


def _canonical(values: Mapping[str, Any]) -> str:
    return json.dumps(dict(values), sort_keys=True, separators=(",", ":"), default=repr)


def case_id(files: CaseFiles, values: Mapping[str, Any]) -> str:
    """The key of a case: 16 hex digits of SHA-256 over every input its result depends on."""
    doc = {
        "version": CASE_KEY_VERSION,
        "command": files.command,
        "scenario": files.scenario_text,
        "airframe": files.airframe_text,
        "fixed": files.fixed,
        "values": dict(values),
    }
    return hashlib.sha256(_canonical(doc).encode("utf-8")).hexdigest()[:16]


def build_cases(spec: SweepSpec) -> list[Case]:
    """Every case of the sweep, in order: the [vary] product (file order), crossed with the samples."""
    files = case_files(spec)
    grid = list(itertools.product(*(values for _, values in spec.axes))) if spec.axes else [()]
    samples: list[dict[str, float]] = [{}]
    if spec.sample_axes:
        u = latin_hypercube(spec.sample_n, len(spec.sample_axes), spec.sample_seed)
        samples = [
            {a.field: float(f"{a.lo + (a.hi - a.lo) * u[i, j]:.12g}") for j, a in enumerate(spec.sample_axes)}
            for i in range(spec.sample_n)
        ]
    cases: list[Case] = []
    for combo in grid:
        for sample in samples:
            values = {f: v for (f, _), v in zip(spec.axes, combo, strict=True)}
            values.update(sample)
            cases.append(Case(len(cases), case_id(files, values), values))
    return cases


# --- building a case's scenario (on the worker) ---------------------------------------------------

_TMP: dict[str, Path] = {}


def _tmp_dir() -> Path:
    if "dir" not in _TMP:
        _TMP["dir"] = Path(tempfile.mkdtemp(prefix="sitl-sweep-"))
        atexit.register(shutil.rmtree, _TMP["dir"], True)
    return _TMP["dir"]


def _write_once(name: str, text: str) -> Path:
    """``text`` in the process's temporary folder under a name that includes its hash."""
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    stem, _, ext = name.rpartition(".")
    path = _tmp_dir() / digest / f"{stem}.{ext}"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return path


def _airframe_copy(text: str, numbers: Mapping[str, Any]) -> str:
    """The airframe file ``text`` with ``numbers`` (``"battery.cell_capacity"`` -> value) put in."""
    doc = tomllib.loads(text)
    for key, value in sorted(numbers.items()):
        section, _, name = key.partition(".")
        entry = doc.get(section, {}).get(name) if name else None
        if not isinstance(entry, dict) or "value" not in entry:
            known = [
                f"{AIRFRAME_PREFIX}{sec}.{k}"
                for sec, table in doc.items()
                if isinstance(table, dict)
                for k, v in table.items()
                if isinstance(v, dict) and "value" in v
            ]
            close = difflib.get_close_matches(AIRFRAME_PREFIX + key, known, n=3)
            hint = f"did you mean: {', '.join(close)}" if close else "see the airframe file's sections"
            raise SweepError(f"unknown airframe field '{AIRFRAME_PREFIX}{key}' ({hint})")
        if isinstance(entry["value"], list):
            raise SweepError(
                f"'{AIRFRAME_PREFIX}{key}' is a list in the airframe file; only scalars are varied"
            )
        was = entry["value"]
        entry["value"] = value
        entry["source"] = f"sitl sweep: varied (airframe file: {was})"
    return tomli_w.dumps(doc)


def case_overrides(files: CaseFiles, values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario overrides, airframe numbers) of a case: [set] first, then the case's values."""
    overrides: dict[str, Any] = copy.deepcopy(files.fixed)
    numbers: dict[str, Any] = {}
    vectors: dict[str, list[float]] = {}
    for name, value in values.items():
        if name.startswith(AIRFRAME_PREFIX):
            numbers[name.removeprefix(AIRFRAME_PREFIX)] = value
            continue
        vec, index = split_field(name)
        if index is None:
            overrides[name] = value
            continue
        if vec not in vectors:
            vectors[vec] = list(files.base_vectors[vec])
        vectors[vec][index] = value
    overrides.update(vectors)
    if numbers and "scenario.airframe" in overrides:
        raise SweepError("vary either scenario.airframe or airframe.* numbers, not both")
    return overrides, numbers


def case_scenario(spec_or_files: SweepSpec | CaseFiles, values: Mapping[str, Any]) -> Scenario:
    """The validated scenario of one case (raises ScenarioError / AirframeError / SweepError)."""
    files = spec_or_files if isinstance(spec_or_files, CaseFiles) else case_files(spec_or_files)
    overrides, numbers = case_overrides(files, values)
    if "scenario.airframe" not in overrides:
        airframe = _airframe_copy(files.airframe_text, numbers) if numbers else files.airframe_text
        overrides["scenario.airframe"] = str(_write_once("airframe.toml", airframe))
    path = _write_once(f"{files.scenario_stem}.toml", files.scenario_text)
    return load_scenario(path, overrides)


# --- validation of the varied values (before anything runs) --------------------------------------


def _check_field(spec: SweepSpec, where: str, name: str, values: tuple[Any, ...]) -> None:
    """Build the base scenario with each value of one field alone; the validators' first line on failure."""
    for v in values:
        try:
            scenario = case_scenario(spec, {name: v})
            if name.startswith(AIRFRAME_PREFIX) or name == "scenario.airframe":
                load_airframe(scenario.airframe_path)  # its ranges and cross-checks
        except (ScenarioError, AirframeError, SweepError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise SweepError(f"{spec.path.name}: {where}: {first}") from None


def check_values(spec: SweepSpec) -> None:
    """Check every value of every varied field (the sampled ones at both ends); raises SweepError.

    Combinations are not checked here (a cross-field rule that two values break together fails
    that case when it runs, and is recorded as its error).
    """
    for f, values in spec.axes:
        _check_field(spec, f'vary."{f}"', f, values)
    for a in spec.sample_axes:
        _check_field(spec, f'sample.fields."{a.field}"', a.field, (a.lo, a.hi))


def load_sweep(path: str | Path, out: str | Path | None = None) -> SweepSpec:
    """Read a sweep file and check it whole, form and values (``out`` overrides ``[sweep] out``).

    Raises :class:`~sitl.sweep.spec.SweepError`, one line naming the field, before anything runs.
    """
    spec = read_sweep(path, out)
    check_values(spec)
    return spec
