"""Shared fixtures: the humanoid plant and short deterministic trials."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from gazedrake.scenario import Scenario
from gazedrake.world.scene import MODELS_DIR


@pytest.fixture(scope="session")
def humanoid_plant():
    """The humanoid alone, root welded as in the scene."""
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(str(MODELS_DIR / "humanoid.urdf"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("root_link"),
                     RigidTransform(RotationMatrix.MakeZRotation(np.pi)))
    plant.Finalize()
    return plant


def deterministic_scenario(**task) -> Scenario:
    """The default scenario with zero decision time (bit-for-bit
    repeatable) and the given task fields."""
    scenario = Scenario()
    scenario.arbiter.decision_time = "zero"
    for key, value in task.items():
        setattr(scenario.task, key, value)
    return scenario
