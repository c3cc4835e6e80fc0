"""No import cycle between the project's modules, nor between its packages (read with ``ast``).

Module graph: an edge for every import of a project module anywhere in a file (inside functions
and ``TYPE_CHECKING`` blocks too, so a lazy import does not hide a cycle); ``from pkg import sub``
is an edge to the submodule ``pkg.sub`` when it is one. A package's ``__init__`` re-exporting its
own modules is not a cycle (Python imports the package first); anything else that loops is.

Package graph: the top-level packages (``common``, ``vehicle``, ``powertrain``, ``sitl``,
``bridges``), with the composition layer of ``sitl`` (``test_layering_bridges.COMPOSITION``: CLI,
run loop, served vehicles, study, pytest plugin) as a node of its own: it sits on top of both
``sitl`` and ``bridges`` by design (docs/ARCHITECTURE.md "Layering"). Any other loop fails.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from test_layering_bridges import _is_composition

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("common", "vehicle", "powertrain", "sitl", "bridges")


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the project's packages."""
    out = {}
    for top in PACKAGES:
        for path in sorted((root / top).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _owner(name: str, modules: Mapping[str, Path]) -> str | None:
    """The project module that importing ``name`` runs last (``a.b.func`` -> ``a.b``)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(source: str, name: str, is_package: bool, modules: Mapping[str, Path]) -> set[str]:
    """The project modules the module ``name`` imports (see the module docstring)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.add(sub if sub in modules else module)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            fn = node.func
            called = fn.attr if isinstance(fn, ast.Attribute) else fn.id if isinstance(fn, ast.Name) else ""
            if called in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.add(node.args[0].value)
    owners = {_owner(m, modules) for m in found if m.split(".")[0] in PACKAGES}
    return {m for m in owners if m and m != name and not name.startswith(m + ".")}


def module_graph(modules: Mapping[str, Path]) -> dict[str, set[str]]:
    return {
        name: imports_of(path.read_text(), name, path.name == "__init__.py", modules)
        for name, path in modules.items()
    }


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def package_graph(
    graph: Mapping[str, Iterable[str]], package_of: Callable[[str], str]
) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for a, targets in graph.items():
        for b in targets:
            pa, pb = package_of(a), package_of(b)
            if pa != pb:
                out.setdefault(pa, set()).add(pb)
    return out


def layer(module: str) -> str:
    """The package-graph node of a module: its top-level package; sitl's composition layer apart."""
    top = module.split(".")[0]
    return "sitl (composition)" if top == "sitl" and _is_composition(module) else top


def _edges(graph: Mapping[str, Iterable[str]], members: list[str], package_of=lambda m: m) -> list[str]:
    """The imports that make a cycle, for the failure message."""
    return sorted(
        f"{a} -> {b}"
        for a, targets in graph.items()
        for b in targets
        if package_of(a) in members and package_of(b) in members and package_of(a) != package_of(b)
    )


# Known cycles, each for its module's owner to remove: the test fails on any other cycle, and when
# a known one is gone (so that its entry goes with it).
KNOWN_MODULE_CYCLES: set[tuple[str, ...]] = set()


def test_no_import_cycle_between_modules():
    graph = module_graph(project_modules())
    assert len(graph) > 50  # the checker read the project
    found = {tuple(c) for c in cycles(graph)}
    new = sorted(found - KNOWN_MODULE_CYCLES)
    assert new == [], [_edges(graph, list(c)) for c in new]
    assert KNOWN_MODULE_CYCLES <= found, "a known cycle is gone: delete its entry"


def test_no_import_cycle_between_packages():
    graph = module_graph(project_modules())
    packages = package_graph(graph, layer)
    assert {"sitl", "bridges", "vehicle"} <= set(packages)
    found = cycles(packages)
    assert found == [], [_edges(graph, c, layer) for c in found]


def test_the_cycle_checker_finds_a_planted_cycle(tmp_path):
    """Three modules in a ring (one import inside a function, one relative), and a package pair."""
    (tmp_path / "vehicle").mkdir()
    (tmp_path / "vehicle" / "__init__.py").write_text("from vehicle import a\n")  # re-export: no cycle
    (tmp_path / "vehicle" / "a.py").write_text("from vehicle.b import thing\n")
    (tmp_path / "vehicle" / "b.py").write_text("def f():\n    import vehicle.c\n")
    (tmp_path / "vehicle" / "c.py").write_text("from . import a\n")
    (tmp_path / "powertrain").mkdir()
    (tmp_path / "powertrain" / "__init__.py").write_text("")
    (tmp_path / "powertrain" / "m.py").write_text("import vehicle.a\n")
    (tmp_path / "vehicle" / "d.py").write_text("from powertrain import m\n")
    graph = module_graph(project_modules(tmp_path))
    assert cycles(graph) == [["vehicle.a", "vehicle.b", "vehicle.c"]]
    assert cycles(package_graph(graph, layer)) == [["powertrain", "vehicle"]]
