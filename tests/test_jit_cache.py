"""The numba cache folder is keyed on the project's sources (common/compile_cache.py, via common/jit.py).

numba's own cache checks only the modification time of the compiled function's file, so an edit
of a module it inlined (powertrain/battery.py into the vehicle kernel) left a stale kernel in
``__pycache__``. The key covers every source file the kernels are built from (and only those: an
edit of the command line keeps the compiled kernels), the directory lives in the user's cache (never
the source tree), and a NUMBA_CACHE_DIR of the user's own is respected.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from common.compile_cache import KEY_MARK, KEYED_SOURCES, PROJECT_ROOT, source_key

PROJECT_PACKAGES = ("common", "vehicle", "powertrain", "sitl", "bridges")


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    """A copy of the keyed sources (the repo is never edited)."""
    for src in KEYED_SOURCES:
        (tmp_path / src).parent.mkdir(parents=True, exist_ok=True)
        if src.endswith(".py"):
            shutil.copy(PROJECT_ROOT / src, tmp_path / src)
        else:
            shutil.copytree(PROJECT_ROOT / src, tmp_path / src, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _module_file(module: str) -> Path | None:
    base = PROJECT_ROOT.joinpath(*module.split("."))
    for path in (base / "__init__.py", base.with_suffix(".py")):
        if path.is_file():
            return path
    return None


def _project_imports(path: Path) -> set[Path]:
    """The project modules ``path`` imports (absolute imports; a package's ``__init__`` too)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    files: set[Path] = set()
    for module in found:
        parts = module.split(".")
        if parts[0] in PROJECT_PACKAGES:
            files |= {f for i in range(1, len(parts) + 1) if (f := _module_file(".".join(parts[:i])))}
    return files


def _keyed(path: Path) -> bool:
    rel = path.relative_to(PROJECT_ROOT).as_posix()
    return any(rel == src or rel.startswith(src.rstrip("/") + "/") for src in KEYED_SOURCES)


def test_the_key_covers_every_module_a_kernel_is_built_from():
    """Every file with a jitted function, and every project module it imports (transitively), is in
    KEYED_SOURCES: an edit of any of them must give a fresh cache."""
    todo = [p for pkg in PROJECT_PACKAGES for p in (PROJECT_ROOT / pkg).rglob("*.py")
            if "njit" in p.read_text() and p.name != "jit.py"]  # fmt: skip
    assert len(todo) > 10  # the kernels were found
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo += _project_imports(path) - seen
    missing = sorted(p.relative_to(PROJECT_ROOT).as_posix() for p in seen if not _keyed(p))
    assert not missing, f"add to common/compile_cache.KEYED_SOURCES: {missing}"


def test_an_edit_of_the_command_line_keeps_the_key(tree: Path):
    key = source_key(tree)
    (tree / "sitl" / "cli").mkdir(parents=True, exist_ok=True)
    (tree / "sitl" / "cli" / "run.py").write_text("X = 1\n")  # not a source of any kernel
    (tree / "sitl" / "run_loop.py").write_text("X = 1\n")
    assert source_key(tree) == key


def test_editing_an_inlined_dependency_changes_the_key(tree: Path):
    key = source_key(tree)
    assert key == source_key(PROJECT_ROOT)  # contents and relative paths, not where the tree is
    battery = tree / "powertrain" / "battery.py"
    battery.write_text(battery.read_text() + "\n# an edit the kernel's file does not see\n")
    edited = source_key(tree)
    assert edited != key and len(edited) == 12
    (tree / "vehicle" / "new_module.py").write_text("X = 1\n")  # a new file counts too
    assert source_key(tree) not in (key, edited)


MODULE = "from common.jit import njit\n\n\n@njit\ndef plus_one(x):\n    return x + 1.0\n"
CHILD = "import numba, probe_mod; assert probe_mod.plus_one(1.0) == 2.0; print(numba.config.CACHE_DIR)"


def _run_child(tmp_path: Path, **env_extra: str) -> str:
    (tmp_path / "probe_mod.py").write_text(MODULE)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", KEY_MARK, "SITL_NO_JIT")}
    env.update(env_extra, PYTHONPATH=f"{PROJECT_ROOT}{os.pathsep}{tmp_path}")
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_cache_is_in_the_user_cache_dir_under_the_key_not_beside_the_source(tmp_path: Path):
    pytest.importorskip("numba")
    cache_home = tmp_path / "xdg"
    got = _run_child(tmp_path, XDG_CACHE_HOME=str(cache_home))
    if sys.platform.startswith("linux"):
        assert Path(got) == cache_home / "quadsitl" / "numba" / source_key()
    assert list(Path(got).rglob("*.nbi")), "the compiled function was cached in the keyed directory"
    assert not list((tmp_path / "__pycache__").glob("*.nbi")), "nothing cached beside the source"


def test_a_numba_cache_dir_of_the_users_own_is_respected(tmp_path: Path):
    pytest.importorskip("numba")
    mine = tmp_path / "mine"
    assert _run_child(tmp_path, NUMBA_CACHE_DIR=str(mine)) == str(mine)
    assert list(mine.rglob("*.nbi"))
