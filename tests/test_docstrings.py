"""Docstrings of the physics code (STYLE: every public function documented, units stated).

* every public function (module level, name without a leading ``_``) in ``powertrain/*.py`` and
  ``vehicle/{rotor,rigid_body,contact,kernel,model}.py`` has a docstring;
* every public *model* function -- one that takes a physical quantity, i.e. a parameter whose name
  carries an SI unit suffix (``_v``, ``_a``, ``_ohm``, ``_s``, ``_m``, ``_kg``, ``_rad_s``, ...) or a
  time step ``dt`` -- states a unit in brackets somewhere in its docstring, like ``[V]`` or
  ``[rad/s]`` (regex ``\\[[^\\]]+\\]``).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FILES = sorted((ROOT / "powertrain").glob("*.py")) + [
    ROOT / "vehicle" / f"{name}.py" for name in ("rotor", "rigid_body", "contact", "kernel", "model")
]
UNIT = re.compile(r"\[[^\]]+\]")
UNIT_SUFFIX = re.compile(
    r"_(v|a|ohm|h|f|s|hz|w|j|c|m|kg|kg_m2|m_s|m_s2|rad|rad_s|deg|n|n_m|n_m_s|us)$|^dt(_s|_us)?$"
)


def _public_functions(path: Path) -> list[ast.FunctionDef]:
    tree = ast.parse(path.read_text())
    return [n for n in tree.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")]


def _takes_quantity(fn: ast.FunctionDef) -> bool:
    args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
    return any(UNIT_SUFFIX.search(a.arg) for a in args)


def _ids(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", FILES, ids=_ids)
def test_public_functions_have_docstrings(path):
    assert path.exists()
    missing = [fn.name for fn in _public_functions(path) if not ast.get_docstring(fn)]
    assert missing == [], f"{_ids(path)}: no docstring on {missing}"


@pytest.mark.parametrize("path", FILES, ids=_ids)
def test_model_functions_state_units(path):
    no_unit = [
        fn.name
        for fn in _public_functions(path)
        if _takes_quantity(fn) and not UNIT.search(ast.get_docstring(fn) or "")
    ]
    assert no_unit == [], f"{_ids(path)}: no [unit] in the docstring of {no_unit}"


def test_the_rule_selects_model_functions():
    """The selection is not empty and covers the core models (a guard against a vacuous test)."""
    selected = {fn.name for path in FILES for fn in _public_functions(path) if _takes_quantity(fn)}
    assert {"rl_exact_step", "bus_voltage", "esc_duty", "rotor_thrust", "switched_substep"} <= selected
    assert {"touchdown_speed", "step_many", "physics_step", "hover_point"} <= selected
