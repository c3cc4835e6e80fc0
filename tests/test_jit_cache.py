"""The numba cache folder is keyed on the project's sources (common/compile_cache.py, via common/jit.py).

numba's own cache checks only the modification time of the compiled function's file, so an edit
of a module it inlined (powertrain/battery.py into the vehicle kernel) left a stale kernel in
``__pycache__``. The key covers every source file of the jitted packages, the directory lives in
the user's cache (never the source tree), and a NUMBA_CACHE_DIR of the user's own is respected.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from common.compile_cache import KEY_MARK, KEYED_PACKAGES, PROJECT_ROOT, source_key


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    """A copy of the keyed packages' sources (the repo is never edited)."""
    for pkg in KEYED_PACKAGES:
        shutil.copytree(PROJECT_ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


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
