"""Palm-down IK reaches the whole declared workspace of each arm."""

import numpy as np
import pytest

from gazedrake.robot.arm_ik import PALM_NORMAL_SIGN, ArmInverseKinematics
from gazedrake.scenario import Scenario, ScenarioError
from gazedrake.workspace_reach import CheckWorkspaceReach, workspace_goals


@pytest.mark.parametrize("side", ["right", "left"])
def test_every_workspace_goal_is_reached_palm_down(humanoid_plant, side):
    solver = ArmInverseKinematics(plant=humanoid_plant, side=side)
    for _, goal in workspace_goals(Scenario(), side):
        result = solver.solve(goal)
        assert result.success, goal
        assert result.position_error < 0.005, goal


def test_palm_faces_down_at_solution(humanoid_plant):
    solver = ArmInverseKinematics(plant=humanoid_plant, side="right")
    result = solver.solve([0.25, -0.1, 0.08])
    context = humanoid_plant.CreateDefaultContext()
    q = humanoid_plant.GetPositions(context)
    q[solver.position_indices] = result.q_arm
    humanoid_plant.SetPositions(context, q)
    rotation = humanoid_plant.GetFrameByName(
        "right_palm").CalcPoseInWorld(context).rotation().matrix()
    normal = rotation[:, 2] * PALM_NORMAL_SIGN["right"]
    assert normal @ [0, 0, -1] > np.cos(np.deg2rad(10.5))


def test_unreachable_goal_reports_failure(humanoid_plant):
    solver = ArmInverseKinematics(plant=humanoid_plant, side="right")
    result = solver.solve([0.8, -0.1, 0.05])
    assert not result.success or result.position_error > 0.005


def test_the_default_workspace_passes_the_reach_check():
    CheckWorkspaceReach(Scenario())


@pytest.mark.parametrize("section, field, value, named", [
    ("workspace", "spawn_x", [0.40, 0.44], "workspace.spawn_x/spawn_y with"),
    ("arms", "release_height", 0.3, "arms.release_height"),
    ("arms", "hover_offset", [0.0, -0.1, 0.15], "arms.hover_offset"),
])
def test_a_goal_out_of_reach_is_refused_naming_its_fields(section, field, value, named):
    scenario = Scenario()
    setattr(getattr(scenario, section), field, value)
    with pytest.raises(ScenarioError, match=named):
        CheckWorkspaceReach(scenario)
