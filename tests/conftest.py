"""Shared test fixtures."""

from __future__ import annotations

import pytest

from vehicle.airframe import Airframe, load_airframe


@pytest.fixture(scope="session")
def iris() -> Airframe:
    """The default airframe."""
    return load_airframe("iris")


@pytest.fixture(scope="session")
def paper() -> Airframe:
    """The paper's airframe."""
    return load_airframe("paper")
