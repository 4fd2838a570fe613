"""GazeController: the camera's optical axis on the fixation point once
settled, and the head-angle solver's behaviour at the limits."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from gazedrake.control.gaze_controller import GazeController
from gazedrake.event_clock import EventClock
from gazedrake.immutable import frozen_array
from gazedrake.messages import FixationCommand
from gazedrake.robot import gaze_geometry
from gazedrake.scenario import GazeConfig


def _controller():
    return GazeController(config=GazeConfig(eyes_time=0.25, neck_time=0.75,
                                            min_fixation_time=0.3))


def _run_to(controller, point, until):
    context = controller.CreateDefaultContext()
    controller.GetInputPort("fixation_command").FixValue(
        context, FixationCommand(1, frozen_array(point)))
    clock = EventClock(Simulator(controller, context))
    clock.AdvanceTo(until)
    return context


@pytest.mark.parametrize("point", [[0.27, 0.0, 0.02], [0.22, -0.20, 0.02],
                                   [0.30, 0.22, 0.02], [1.0, 0.3, 0.4]])
def test_optical_axis_on_point_after_settle_time(point):
    controller = _controller()
    context = _run_to(controller, point, 0.80)
    gaze = controller.GetOutputPort("gaze_state").Eval(context)
    assert gaze.settled(context.get_time())
    head = controller.GetOutputPort("head_positions").Eval(context)
    assert np.rad2deg(gaze_geometry.pointing_error(head, point)) < 1.0


def test_not_settled_before_the_neck_has_moved():
    controller = _controller()
    context = _run_to(controller, [0.22, -0.20, 0.02], 0.40)
    gaze = controller.GetOutputPort("gaze_state").Eval(context)
    assert not gaze.settled(context.get_time())
    assert gaze.settle_time == pytest.approx(gaze.t_start + 0.75)


def test_unreachable_point_is_clamped_to_the_limits():
    behind = [-1.0, 0.0, 0.3]
    q = gaze_geometry.solve_head_angles(behind)
    assert np.all(q >= gaze_geometry.LOWER - 1e-9)
    assert np.all(q <= gaze_geometry.UPPER + 1e-9)


def test_refixating_the_same_point_costs_the_minimum_time():
    controller = _controller()
    point = [0.27, 0.0, 0.02]
    context = _run_to(controller, point, 1.0)
    controller.GetInputPort("fixation_command").FixValue(
        context, FixationCommand(2, frozen_array(point)))
    EventClock(Simulator(controller, context)).AdvanceTo(1.02)
    gaze = controller.GetOutputPort("gaze_state").Eval(context)
    assert gaze.fixation_id == 2
    assert gaze.settle_time - gaze.t_start == pytest.approx(0.3)


@pytest.mark.parametrize("point", [[0.27, 0.0, 0.02], [0.22, -0.20, 0.02],
                                   [0.45, 0.25, 0.0]])
def test_both_eyes_fixate_a_reachable_point(point):
    q = gaze_geometry.solve_head_angles(point, np.zeros(6))
    for side in ("right", "left"):
        assert np.rad2deg(gaze_geometry.pointing_error(q, point, side)) < 0.1
