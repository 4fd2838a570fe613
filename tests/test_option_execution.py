"""Option durations, reach errors and goals (Table II)."""

import numpy as np
import pytest

from gazedrake.control import option_execution as execution
from gazedrake.random_streams import stream_rng
from gazedrake.scenario import Scenario
from gazedrake.task_model import Option

TABLE_II = {Option.MOVE_TO_OBJECT: 2.65, Option.MOVE_TO_TABLE: 2.95,
            Option.MOVE_TO_CONTAINER: 3.25, Option.GRASP_OBJECT: 2.87,
            Option.RELEASE_OBJECT: 1.0}


@pytest.mark.parametrize("option", list(Option))
def test_duration_means_match_table_ii(option):
    scenario = Scenario()
    mean = scenario.arms.option_mean_durations[option]
    assert mean == TABLE_II[option]
    draws = [execution.draw_duration(mean, scenario.arms.duration_spread,
                                     stream_rng(0, "right_arm", i))
             for i in range(200)]
    assert np.mean(draws) == pytest.approx(mean, rel=0.05)
    assert np.std(draws) > 0.02 * mean
    assert min(draws) > 0


def test_reach_error_has_the_configured_spread():
    errors = np.array([execution.draw_reach_error(
        0.003, stream_rng(0, "left_arm", i)) for i in range(2000)])
    assert np.all(errors[:, 2] == 0)
    np.testing.assert_allclose(errors[:, :2].std(axis=0), 0.003, rtol=0.1)


def test_goals_sit_above_the_target():
    geometry = execution.OptionGeometry(
        table_height=0.0, hover_offset_right=(0.0, -0.05, 0.06),
        grasp_height=0.03,
        release_height=0.08, rest_xy_right=(0.22, -0.10))
    target = np.array([0.25, -0.1, 0.02])
    palm = np.array([0.2, -0.2, 0.1])
    hover = execution.palm_goal(Option.MOVE_TO_OBJECT, target, palm,
                                "right", geometry)
    np.testing.assert_allclose(hover, [0.25, -0.15, 0.08])
    left = execution.palm_goal(Option.MOVE_TO_OBJECT, target * [1, -1, 1],
                               palm, "left", geometry)
    np.testing.assert_allclose(left, [0.25, 0.15, 0.08])
    grasp = execution.palm_goal(Option.GRASP_OBJECT, target, palm, "right",
                                geometry)
    np.testing.assert_allclose(grasp, [0.25, -0.1, 0.05])
    rest = execution.palm_goal(Option.MOVE_TO_TABLE, None, palm, "left",
                               geometry)
    np.testing.assert_allclose(rest, [0.22, 0.10, 0.08])
    release = execution.palm_goal(Option.RELEASE_OBJECT, None, palm,
                                  "left", geometry)
    np.testing.assert_allclose(release, palm)


def test_a_release_aims_to_the_outside_of_the_container_estimate_on_either_side():
    """moveToContainer leaves the palm at release height ``release_offset``
    from the container's estimate, mirrored in y for the left arm: to the
    outside on both sides, where the hand leaves the container in view."""
    geometry = execution.OptionGeometry(
        table_height=0.0, hover_offset_right=(0.0, -0.05, 0.06), grasp_height=0.03,
        release_height=0.08, rest_xy_right=(0.22, -0.10), release_offset_right=(0.0, -0.02))
    container = np.array([0.24, -0.24, 0.015])
    palm = np.array([0.2, -0.2, 0.1])
    right = execution.palm_goal(Option.MOVE_TO_CONTAINER, container, palm, "right", geometry)
    np.testing.assert_allclose(right, [0.24, -0.26, 0.08])
    left = execution.palm_goal(Option.MOVE_TO_CONTAINER, container * [1, -1, 1], palm, "left", geometry)
    np.testing.assert_allclose(left, [0.24, 0.26, 0.08])
