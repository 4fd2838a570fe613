"""The map diagnosis: its log measures on a synthetic log with known
answers, and the geometry of the search points' views."""

import numpy as np
import pytest
from conftest import EYE

from gazedrake.experiment import map_diagnosis as diagnosis
from gazedrake.perception.model.observation_model import ObservationModel

SEARCH_POINTS = np.array([[0.27, 0.0, 0.02], [0.26, -0.10, 0.02], [0.24, -0.24, 0.02], [0.26, 0.10, 0.02],
                          [0.24, 0.24, 0.02]])


def _events():
    return [
        {"time": 0.0, "event": "spawn", "entity": 2, "position": [0.26, -0.1, 0.02]},
        {"time": 0.0, "event": "option_start", "arm": "right", "option": "moveToTable"},
        {"time": 2.0, "event": "option_end", "arm": "right", "option": "moveToTable", "success": True},
        {"time": 2.0, "event": "decision", "point": [0.27, 0.0, 0.02], "entity": -1, "values": {"fallback": 1.0}},
        {"time": 2.0, "event": "fixation_start", "fixation": 1, "point": [0.27, 0.0, 0.02]},
        {"time": 2.75, "event": "observation", "fixation": 1, "estimates": {"2": [0.263, -0.1]}},
        {"time": 3.0, "event": "decision", "point": [0.24, 0.24, 0.02], "entity": -1, "values": {"fallback": 1.0}},
        {"time": 3.0, "event": "decision", "point": [0.27, 0.0, 0.02], "entity": 2, "values": {"fallback": 0.0}},
        {"time": 4.0, "event": "option_start", "arm": "right", "option": "moveToObject"},
        {"time": 7.0, "event": "option_end", "arm": "right", "option": "moveToObject", "success": False},
        {"time": 8.0, "event": "grasp", "entity": 2, "success": True},
        {"time": 9.0, "event": "observation", "fixation": 1, "estimates": {"2": [0.5, 0.5]}},
        {"time": 9.5, "event": "fixation_start", "fixation": 2, "point": [0.24, 0.24, 0.02]},
        {"time": 9.9, "event": "observation", "fixation": 2, "estimates": {"2": [0.26, -0.1], "0": [0.3, 0.3]}},
        {"time": 50.0, "event": "spawn", "entity": 3, "position": [0.26, 0.1, 0.02]},
        {"time": 90.0, "event": "option_start", "arm": "left", "option": "moveToObject"},
    ]


def test_arm_activity_counts_options_and_idle_seconds():
    activity = diagnosis.arm_activity(_events(), 100.0)
    assert activity["right"]["options"] == 2 and activity["right"]["failed"] == 1
    assert activity["right"]["busy_s"] == pytest.approx(5.0) and activity["right"]["idle_s"] == pytest.approx(95.0)
    assert activity["left"]["busy_s"] == pytest.approx(10.0)   # still running at the end
    assert activity["left"]["by_option"] == {"moveToObject": 1}


def test_decision_shares_name_the_fallback_targets():
    shares = diagnosis.decision_shares(_events(), SEARCH_POINTS)
    assert shares == {"decisions": 3, "fallbacks": 2,
                      "fallback_targets": {"table centre": 1, "left container": 1},
                      "object_looks": 1, "distinct_points": 2}


def test_repeated_sightings_are_those_of_an_object_from_a_point_it_was_seen_from():
    """Object 2 seen twice from fixation 1's point (once a repeat), once from fixation 2's; the
    container's sighting does not count."""
    assert diagnosis.repeated_sightings(_events()) == {"sightings": 3, "repeats": 1}


def test_discovery_delays_run_to_the_first_sighting_or_the_end():
    np.testing.assert_allclose(diagnosis.discovery_delays(_events(), 100.0), [2.75, 50.0])


def test_sighting_misfit_uses_resting_objects_only():
    model = ObservationModel.synthetic(EYE, foveal_std=0.003, peripheral_std=0.003)
    misfit = diagnosis.sighting_misfit(_events(), model)
    assert misfit["sightings"] == 1          # the sighting after the grasp has no known truth
    assert misfit["mean_d2"] == pytest.approx((0.003 / 0.003) ** 2)
    assert misfit["mean_error_mm"] == pytest.approx(3.0)


def test_model_difference_of_a_model_with_itself_is_nil():
    model = ObservationModel.synthetic(EYE)
    model = ObservationModel(model.bin_edges, model.means, model.covs, np.ones(model.n_cells), EYE)
    same = diagnosis.model_difference(model, model)
    assert same["std_ratio_median"] == pytest.approx(1.0) and same["mean_shift_mm"] == 0.0
    wider = ObservationModel(model.bin_edges, model.means, 4.0 * model.covs, model.counts, EYE)
    assert diagnosis.model_difference(wider, model)["std_ratio_median"] == pytest.approx(2.0)


def _coverage(fov_y_deg):
    from gazedrake.agent import search_points
    from gazedrake.scenario import LoadScenario
    scenario = LoadScenario(data=f"camera: {{focal: !FovDegrees {{y: {fov_y_deg!r}}}}}", check_files=False)
    height = scenario.table.top_height + 0.02
    points = search_points(scenario, type("Scene", (), {"object_height": staticmethod(lambda: height)}))
    return diagnosis.search_point_coverage(scenario, points, height)


def test_a_look_marks_searched_the_share_of_each_spawn_region_it_shows_whole():
    """The map's 31-degree mechanism, fixed: the arbiter counted a search
    point as searched when the point itself was in view, so from 30.9
    degrees one look at the table centre cleared both spawn regions while
    it showed each whole over less than half its area. Now it marks the
    spawn cells where an object would be seen whole: at every field of
    view and search point, the share marked is the share seen whole, to
    within the cells' resolution (1/16) and the sampling of the area."""
    for fov in (23.2, 30.9, 38.6, 46.3):
        for name, row in _coverage(fov).items():
            for side in ("right", "left"):
                assert abs(row[f"{side} cells marked"] - row[f"{side} spawn"]) <= 0.15, (fov, name, side)
    thirty_one = _coverage(30.9)["table centre"]
    assert max(thirty_one["right cells marked"], thirty_one["left cells marked"]) <= 0.5
