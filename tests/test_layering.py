"""Import layering of ARCHITECTURE.md, checked on the source with ``ast`` (nothing is imported).

* ``common/`` (the shared mechanisms) imports nothing of the project;
* ``vehicle/`` and ``powertrain/`` (the physics) import nothing from ``sitl`` or ``bridges``;
* ``sitl/autopilot/`` (when it exists) imports neither ``vehicle`` nor ``powertrain``: it sees the
  vehicle only through the message records of ``sitl/messages.py``.

Every ``import``/``from ... import`` anywhere in a file counts (also inside functions and
``TYPE_CHECKING`` blocks), and so do ``importlib.import_module("...")``/``__import__("...")`` with a
literal name. Relative imports stay inside their own top-level package, so they cannot break the
rule and are skipped. Import cycles: ``test_layering_cycles.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def imported_modules(source: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every absolute import in ``source``."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else fn.id if isinstance(fn, ast.Name) else ""
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return found


def _violations(package: str, forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no Python files under {package}/"
    for path in files:
        for line, module in imported_modules(path.read_text()):
            if module.split(".")[0] in forbidden:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    return bad


@pytest.mark.parametrize("package", ["vehicle", "powertrain"])
def test_physics_imports_no_sitl_or_bridges(package):
    assert _violations(package, ("sitl", "bridges")) == []


def test_common_imports_nothing_of_the_project():
    assert _violations("common", ("sitl", "bridges", "vehicle", "powertrain")) == []


def test_autopilot_imports_no_physics():
    assert (ROOT / "sitl" / "autopilot" / "autopilot.py").is_file()  # the checker has files to read
    assert _violations("sitl/autopilot", ("vehicle", "powertrain")) == []


def test_the_checker_catches_every_form():
    source = (
        "import numpy, sitl.scenario\n"
        "from bridges.logs import columnar\n"
        "from . import sibling\n"
        "def f():\n"
        "    import vehicle.kernel\n"
        "    importlib.import_module('powertrain.motor')\n"
    )
    assert [m for _, m in imported_modules(source)] == [
        "numpy",
        "sitl.scenario",
        "bridges.logs",
        "vehicle.kernel",
        "powertrain.motor",
    ]
