"""The GazeArbiter on its own: what it hands a strategy, in particular the
spawn cells' staleness as production computes and uses it."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import CameraConfig

from gazedrake.arm_model.qmdp import ArmModel, SuccessModel
from gazedrake.decision.arbiter import GazeArbiter
from gazedrake.decision.gaze_strategies import GazeChoice
from gazedrake.decision.strategies import ProblemStrategy
from gazedrake.event_clock import EventClock
from gazedrake.immutable import frozen_array
from gazedrake.messages import ArmOutlook, GazeState
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.robot import gaze_geometry
from gazedrake.scenario import Scenario
from gazedrake.task_model import SIDES, ArmPosition, ArmState, HandStatus, TableStatus

LOOK = np.array([0.30, -0.15, 0.02])
SEARCH_POINTS = np.array([[0.30, -0.15, 0.02], [0.30, 0.60, 0.02]])
"""The first is where the eyes look; the second is far outside the view."""

SPAWN_CELLS = {"right": SEARCH_POINTS, "left": SEARCH_POINTS[1:]}
"""The right side's cells: one where the eyes look, one far outside the
view; the left side's: the far one."""

IDLE = ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.EMPTY)


class RecordingStrategy:
    """Looks at the table centre and keeps what it was given."""

    deliberates = False

    def __init__(self):
        self.inputs = []

    def decide(self, inputs):
        self.inputs.append(inputs)
        return GazeChoice(np.array([0.27, 0.0, 0.02]), -1, {})


def _wide_view_scenario() -> Scenario:
    """The default scenario with a camera of 50 degrees vertical (320x240),
    for which the cases below were worked out."""
    scenario = Scenario()
    scenario.camera.focal = CameraConfig.FovDegrees(y=50.0)
    return scenario


def _decide_once(time, placements):
    """Runs the arbiter alone to one decision at ``time`` with the eyes
    settled on ``LOOK``; returns the strategy's inputs."""
    strategy = RecordingStrategy()
    scenario = _wide_view_scenario()
    scenario.arbiter.decision_time = "zero"
    arbiter = GazeArbiter(
        strategy=strategy, config=scenario.arbiter, camera=scenario.camera, task=scenario.task,
        spawn_cells=SPAWN_CELLS, object_radius=0.02)
    context = arbiter.CreateDefaultContext()
    context.SetTime(time)
    q_head = gaze_geometry.solve_head_angles(LOOK)
    arbiter.GetInputPort("gaze_state").FixValue(context, GazeState(
        0, frozen_array(LOOK), 0.0, 0.0, frozen_array(q_head),
        frozen_array(q_head)))
    arbiter.GetInputPort("beliefs").FixValue(context, BeliefSet(
        placements=placements))
    for side in SIDES:
        arbiter.GetInputPort(f"{side}_arm_outlook").FixValue(
            context, ArmOutlook(side, IDLE, needs_search=True))
    EventClock(Simulator(arbiter, context)).AdvanceTo(time)
    assert len(strategy.inputs) == 1
    return strategy.inputs[0]


@pytest.mark.parametrize("time, placements, expected", [
    (0.0, 0, 2.0), (130.0, 1, 5.0), (59.9, 3, 5.0)])
def test_staleness_counts_the_objects_expected_since_a_cell_was_seen(
        time, placements, expected):
    """Initial objects, one per spawn period, one per placement: the cell
    in view has just been seen, the other never was since the start."""
    inputs = _decide_once(time, placements)
    np.testing.assert_array_equal(inputs.spawn_unseen["right"],
                                  [0.0, expected])
    np.testing.assert_array_equal(inputs.spawn_unseen["left"], [expected])


def test_the_gaze_problem_reads_the_staleness_as_objects(q, model):
    """As production passes it on: p_new = 1 - 2^-k for k expected objects
    unseen in a view of the whole region, k times the share of the cells in
    view for part of it (the far point's view holds one of the two right
    cells)."""
    inputs = _decide_once(130.0, 1)
    scenario = _wide_view_scenario()
    scenario.arbiter.n_imaginary_observations = 5
    strategy = ProblemStrategy(
        scenario=scenario, arm=ArmModel(q=q, discount=0.9, success=SuccessModel(0.01)), model=model,
        search_points=SEARCH_POINTS, spawn_regions=SPAWN_CELLS, container_views={})
    problem = strategy.problem(inputs)
    p_new = problem.p_new()
    np.testing.assert_allclose(p_new["right"], [0.0, 1.0 - 2.0**-2.5])
    np.testing.assert_allclose(p_new["left"], [0.0, 1.0 - 2.0**-5])
    assert [a.side for a in problem.arms] == list(SIDES)
