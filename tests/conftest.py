"""Shared test fixtures."""

from __future__ import annotations

import os

import pytest

from common.compile_cache import KEY_MARK, default_cache_dir
from vehicle.airframe import Airframe, load_airframe

# the compiled-kernel cache of this user (HOME is still the real one while conftest is imported)
USER_NUMBA_CACHE_DIR = str(default_cache_dir())


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests marked ``long`` (tens of seconds alone) first, the rest in their order. Under pytest-xdist
    (``.ci/run``) a worker takes the next test as it frees up: a long test handed out last kept one
    worker busy minutes after the other ran out of work (the cold-cache test, alphabetically late);
    started first, the short tests fill in around it. The order within each kind is kept."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)


@pytest.fixture(scope="session")
def iris() -> Airframe:
    """The default airframe."""
    return load_airframe("iris")


@pytest.fixture(scope="session")
def paper() -> Airframe:
    """The paper's airframe."""
    return load_airframe("paper")


@pytest.fixture()
def pytester(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> pytest.Pytester:
    """pytest's ``pytester`` with this user's compile cache.

    pytester points HOME at its temporary folder, so a simulator the inner test starts would look
    for its compiled kernels under that empty HOME and compile them all afresh (50-150 s each, what
    the cold-cache test in test_served_run.py is for). A NUMBA_CACHE_DIR of the user's own is kept.
    """
    given = os.environ.get("NUMBA_CACHE_DIR")
    if not given or given == os.environ.get(KEY_MARK):
        monkeypatch.setenv("NUMBA_CACHE_DIR", USER_NUMBA_CACHE_DIR)
        monkeypatch.delenv(KEY_MARK, raising=False)  # a child takes it as is, does not recompute
    return pytester
