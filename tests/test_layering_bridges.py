"""The direction between ``sitl`` and ``bridges`` (docs/ARCHITECTURE.md "Layering"), on the source.

``bridges/`` import only the core of ``sitl`` (records, simulation, scenario, clock, scheduler,
autopilot, embedded backend), never its composition layer (the CLI, the run loop, the served
vehicle, the study harness, the pytest plugin); the core of ``sitl`` imports no bridge. So the
composition layer sits on top of both, and the two packages form no cycle.
"""

from __future__ import annotations

from pathlib import Path

from test_layering import imported_modules

ROOT = Path(__file__).resolve().parent.parent
# the composition layer: it may import bridges (and everything else)
COMPOSITION = ("sitl.cli", "sitl.runner", "sitl.run_loop", "sitl.endurance", "sitl.pytest_plugin",
               "sitl.study", "sitl.sweep", "sitl.report", "sitl.__main__")  # fmt: skip


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_composition(module: str) -> bool:
    return any(module == c or module.startswith(c + ".") for c in COMPOSITION)


def test_bridges_import_no_sitl_composition_module():
    bad = []
    for path in sorted((ROOT / "bridges").rglob("*.py")):
        for line, module in imported_modules(path.read_text()):
            if module.startswith("sitl") and _is_composition(module):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert bad == []


def test_sitl_core_imports_no_bridge():
    bad = []
    files = sorted((ROOT / "sitl").rglob("*.py"))
    assert files
    for path in files:
        if _is_composition(_module_name(path)):
            continue
        for line, module in imported_modules(path.read_text()):
            if module.split(".")[0] == "bridges":
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert bad == []
