"""Shared fixtures: the built-in robots, built once per session."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er

BUILTIN_NAMES = ("seed7", "seed5", "panda", "iiwa14")


@pytest.fixture(scope="session")
def robots() -> dict[str, er.Robot]:
    return {name: er.load_robot(name) for name in BUILTIN_NAMES}


@pytest.fixture(params=BUILTIN_NAMES)
def robot(request: pytest.FixtureRequest, robots: dict[str, er.Robot]) -> er.Robot:
    return robots[request.param]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
