"""Shared fixtures: the humanoid plant and short deterministic trials."""

import pytest

from gazedrake.scenario import Scenario
from gazedrake.world.scene import MakeHumanoidPlant


@pytest.fixture(scope="session")
def humanoid_plant():
    """The humanoid alone, root welded as in the scene."""
    return MakeHumanoidPlant()


def deterministic_scenario(**task) -> Scenario:
    """The default scenario with zero decision time (bit-for-bit
    repeatable) and the given task fields."""
    scenario = Scenario()
    scenario.arbiter.decision_time = "zero"
    for key, value in task.items():
        setattr(scenario.task, key, value)
    return scenario
