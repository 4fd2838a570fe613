"""Whether a scenario's task can be done as declared: each palm reaches,
palm down, every goal the arm options of the scenario use.

The goals are those ``tests/test_arm_ik.py`` checks for the default
scenario: the hover and grasp points over a 5 x 5 grid of each spawn
region, the release point over a 3 x 3 grid of each container (2 cm
apart) and the rest point. ``CheckWorkspaceReach`` solves them with the
arms' own IK (``robot.arm_ik``) before a trial, so that a spawn region the
arm cannot reach, a hover offset of 50 cm or a release height of 3 m is
refused up front, naming the fields, instead of a trial that places
nothing.
"""

import functools

import numpy as np

from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.scenario import Scenario, ScenarioError
from gazedrake.task_model import SIDE_SIGN, SIDES, side_xy
from gazedrake.world.scene_models import OBJECT_RADIUS

REACH_TOLERANCE = 0.005
"""A goal counts as reached when IK puts the palm within 5 mm of it: half
the paper's 1 cm grasp sensitivity (the tolerance of tests/test_arm_ik.py)."""

SPAWN_FIELDS = "workspace.spawn_x/spawn_y"


def workspace_goals(scenario: Scenario, side: str) -> list[tuple[str, np.ndarray]]:
    """Every palm goal the options of ``side``'s arm use, each with the
    fields that place it: hover and grasp heights over a grid of the spawn
    region, release height over the container and the rest point."""
    arms, workspace = scenario.arms, scenario.workspace
    object_z = scenario.table.top_height + OBJECT_RADIUS
    release_z = scenario.table.top_height + arms.release_height
    hover = np.array(arms.hover_offset) * [1, SIDE_SIGN[side], 1]
    goals = []
    for x in np.linspace(*workspace.spawn_x, 5):
        for y in np.linspace(*workspace.spawn_y, 5):
            xy = side_xy([x, y], side)
            goals += [(f"{SPAWN_FIELDS} with arms.hover_offset",
                       np.array([*xy, object_z]) + hover),
                      (f"{SPAWN_FIELDS} with arms.grasp_height",
                       np.array([*xy, object_z + arms.grasp_height]))]
    cx, cy = np.add(workspace.container_xy, arms.release_offset)
    for dx in (-0.02, 0.0, 0.02):
        for dy in (-0.02, 0.0, 0.02):
            goals.append(("workspace.container_xy with arms.release_offset and arms.release_height",
                          np.array([*side_xy([cx + dx, cy + dy], side),
                                    release_z])))
    goals.append(("workspace.rest_xy with arms.release_height",
                  np.array([*side_xy(workspace.rest_xy, side), release_z])))
    return goals


@functools.cache
def _solvers() -> dict:
    """One IK solver per arm, on a humanoid plant of its own (the trial's
    solvers are not touched)."""
    from gazedrake.world.scene import MakeHumanoidPlant
    plant = MakeHumanoidPlant()
    return {side: ArmInverseKinematics(plant=plant, side=side)
            for side in SIDES}


def _geometry(scenario: Scenario) -> tuple:
    """The fields the goals depend on, as a hashable key."""
    arms, workspace = scenario.arms, scenario.workspace
    return (scenario.table.top_height, tuple(workspace.spawn_x),
            tuple(workspace.spawn_y), tuple(workspace.container_xy),
            tuple(workspace.rest_xy), tuple(arms.hover_offset),
            arms.grasp_height, arms.release_height)


def CheckWorkspaceReach(scenario: Scenario) -> None:
    """Raises ``ScenarioError`` naming the fields of the first goal a palm
    does not reach palm-down (``workspace_goals``). Each geometry is solved
    once per process (about 0.3 s, and 1 s for the plant the first time)."""
    message = _unreached(_geometry(scenario))
    if message:
        raise ScenarioError(message)


@functools.lru_cache(maxsize=16)
def _unreached(geometry: tuple) -> str:
    """The one-line refusal for ``geometry`` (see ``_geometry``), or ""."""
    top, spawn_x, spawn_y, container, rest, hover, grasp, release = geometry
    scenario = Scenario()
    scenario.table.top_height = top
    scenario.workspace.spawn_x, scenario.workspace.spawn_y = spawn_x, spawn_y
    scenario.workspace.container_xy, scenario.workspace.rest_xy = \
        container, rest
    scenario.arms.hover_offset = hover
    scenario.arms.grasp_height, scenario.arms.release_height = grasp, release
    for side, solver in _solvers().items():
        for fields, goal in workspace_goals(scenario, side):
            result = solver.solve(goal)
            if not (result.success
                    and result.position_error < REACH_TOLERANCE):
                return (f"{fields}: no palm-down posture of the {side} "
                        f"arm reaches {np.round(goal, 3).tolist()} (IK's "
                        f"best is {result.position_error * 100:.1f} cm off)")
    return ""
