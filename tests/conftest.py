"""Shared test fixtures: small problem factories with known answers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from mpc_casadi.config import Scenario, load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

settings.register_profile(
    "default", deadline=None, suppress_health_check=[HealthCheck.too_slow], max_examples=40
)
# CI replays the same examples every run: a landing never hinges on a lucky draw, while
# local runs keep exploring new ones (and hypothesis's database replays past failures).
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "default")


@pytest.fixture
def thesis():
    """Loader of the shipped thesis scenarios by name."""

    def load(name: str) -> Scenario:
        return load_scenario(SCENARIOS / f"{name}.yaml")

    return load


@pytest.fixture
def free_space() -> Scenario:
    """A straight reference with nothing in the way."""
    return scenario_from_dict(
        {
            "name": "free",
            "duration": 40.0,
            "robot": {"start": [0.0, 0.0, 0.0]},
            "reference": {"waypoints": [[0.0, 0.5], [8.0, 0.5]], "speed": 0.3},
        }
    )
