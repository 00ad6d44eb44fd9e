"""Fixtures shared by the OCP tests: TALOS and its flat walk (built once per module)."""

from __future__ import annotations

import pytest

from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


@pytest.fixture(scope="module")
def sequence():
    return load_scenario("flat_walk").sequence
