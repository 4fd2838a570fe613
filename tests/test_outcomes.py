"""The task's two success rules (``arm_model.outcomes``), their one owner:
the magnet grasp and the release over the container's footprint, the
boundary included, and the success model that predicts them (with no reach
error, exactly these rules)."""

import numpy as np
import pytest

from gazedrake.arm_model.outcomes import FOOTPRINT_HALF_SIZE, grasp_holds, over_footprint, planar_distances
from gazedrake.arm_model.qmdp import SuccessModel
from gazedrake.task_model import CONTAINER_SIZE


def test_a_grasp_holds_within_the_sensitivity_in_the_table_plane():
    sensitivity = 2.0**-6                                  # exact binary offsets: the boundary is exact
    palm = np.array([0.25, -0.125, 0.09])                  # the palm's height plays no part
    offsets = np.array([[0.0, sensitivity], [sensitivity, 0.0], [0.0, sensitivity + 2.0**-20],
                        [2.0**-7, 2.0**-7], [0.75 * sensitivity, 0.75 * sensitivity]])
    objects = np.column_stack([palm[:2] + offsets, [0.02, 0.05, 0.02, 0.0, 0.02]])
    distances = planar_distances(palm, objects)
    np.testing.assert_allclose(distances, np.hypot(*offsets.T), rtol=1e-15)
    assert [grasp_holds(d, sensitivity) for d in distances] == [True, True, False, True, False]
    assert grasp_holds(0.0, 0.0) and not grasp_holds(1e-12, 0.0)


def test_a_release_places_the_object_over_the_container_footprint_on_both_axes():
    assert FOOTPRINT_HALF_SIZE == CONTAINER_SIZE[0] / 2 == CONTAINER_SIZE[1] / 2
    container = np.array([0.25, -0.25])                    # exact binary sums with the offsets below
    h = FOOTPRINT_HALF_SIZE
    for offset, placed in [((0, 0), True), ((0.0625, -0.0625), False), ((0.046875, -0.046875), True),
                           ((-0.046875, 0.0625), False), ((0.7 * h, 0.7 * h), True), ((h + 1e-6, 0), False),
                           ((0, -h - 1e-6), False)]:
        palm = [*(container + offset), 0.12]
        assert over_footprint(palm, container) is placed, offset


@pytest.mark.parametrize("kind", ["object", "container"])
def test_the_success_model_without_reach_error_is_the_rules(kind):
    """What the arm and the gaze predict with no reach error is what the
    world judges, offset by offset, with the footprint the rules use."""
    model = SuccessModel(0.01)
    assert model.container_half_size == FOOTPRINT_HALF_SIZE
    offsets = np.random.default_rng(4).uniform(-0.08, 0.08, (5000, 2))
    predicted = model.probability(offsets, kind)
    if kind == "object":
        judged = [grasp_holds(d, 0.01) for d in planar_distances([0.0, 0.0], offsets)]
    else:
        judged = [over_footprint(offset, [0.0, 0.0]) for offset in offsets]
    np.testing.assert_array_equal(predicted, np.array(judged, float))
