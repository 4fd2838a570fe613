"""The calibration benchmark pairs each grasp's prediction with its outcome
and bins them."""

import pytest

from gazedrake.benchmarks.calibration import Grasp, failure_rates, grasps_of, reliability, wilson_interval


def _start(arm, p, option="graspObject"):
    return {"event": "option_start", "arm": arm, "option": option,
            "predicted_success": p}


def _end(arm, success, option="graspObject"):
    return {"event": "option_end", "arm": arm, "option": option,
            "success": success}


def test_each_grasp_is_paired_with_its_own_arms_outcome():
    events = [_start("right", 0.9), _start("left", 0.6),
              {"event": "option_start", "arm": "right",
               "option": "moveToObject"},
              _end("left", False), _end("right", True),
              _end("right", True, option="moveToObject")]
    assert grasps_of(events, 0.01) == [Grasp(0.01, 0.6, False),
                                       Grasp(0.01, 0.9, True)]


def test_reliability_bins_and_failure_rates():
    grasps = ([Grasp(0.01, 0.99, True)] * 9 + [Grasp(0.01, 0.99, False)]
              + [Grasp(0.02, 0.6, True)] * 2)
    bins = reliability(grasps)
    assert [b["grasps"] for b in bins] == [2, 10]
    assert bins[1]["predicted"] == pytest.approx(0.99)
    assert bins[1]["observed"] == pytest.approx(0.9)
    rates = {r["sensitivity"]: r for r in failure_rates(grasps)}
    assert rates[0.01]["observed_failure"] == pytest.approx(0.1)
    assert rates[0.01]["predicted_failure"] == pytest.approx(0.01)
    assert rates[0.02]["predicted_failure"] == pytest.approx(0.4)


def test_wilson_interval_matches_a_hand_computed_case():
    # 9 of 10: p = 0.9, z^2 = 3.8415: centre (0.9 + 0.19207) / 1.38415 =
    # 0.78898, half 1.96 * sqrt(0.009 + 0.0096037) / 1.38415 = 0.19314
    low, high = wilson_interval(9, 10)
    assert (low, high) == pytest.approx((0.5958, 0.9821), abs=1e-4)
    assert wilson_interval(0, 5)[0] == 0.0 and wilson_interval(5, 5)[1] == 1.0
    assert 0.0 < wilson_interval(5, 5)[0] < 1.0   # not empty at 100%


def test_every_bin_has_its_wilson_interval():
    grasps = [Grasp(0.005, 0.2, True)] + [Grasp(0.005, 0.2, False)] * 3
    (row,) = reliability(grasps)
    assert row["observed"] == pytest.approx(0.25)
    assert (row["observed_low"], row["observed_high"]) == pytest.approx(
        wilson_interval(1, 4))
    assert row["observed_low"] < row["predicted"] < row["observed_high"]


def test_the_calibration_run_grasps_whatever_the_belief_predicts():
    """Over an object whose belief predicts little, the Q-MDP arm does not
    grasp; the calibration device does."""
    from gazedrake.control.calibration_policy import GraspWhateverPolicy
    from gazedrake.task_model import ArmPosition, HandStatus, Option

    class Arm:
        hand_status, arm_position, target_id = (HandStatus.EMPTY,
                                                ArmPosition.ON_OBJECT, 7)

    class Unsure:
        def choose(self, side, arm, beliefs, palm):
            return Option.MOVE_TO_TABLE, -1

        def success_probability(self, side, arm, beliefs):
            return 0.1

    beliefs = {7: object()}
    device = GraspWhateverPolicy(Unsure())
    assert device.choose("right", Arm(), beliefs, None) == (
        Option.GRASP_OBJECT, 7)
    assert device.success_probability("right", Arm(), beliefs) == 0.1
    Arm.arm_position = ArmPosition.ON_TABLE
    assert device.choose("right", Arm(), beliefs, None) == (
        Option.MOVE_TO_TABLE, -1)


def test_the_calibration_run_is_a_scenario_setting():
    from gazedrake.benchmarks.calibration import scenarios
    from gazedrake.scenario import LoadScenario
    (yaml, _), *_ = scenarios(trials=1, calibration_grasps=True)
    assert LoadScenario(data=yaml).policy.calibration_grasps
    assert not LoadScenario().policy.calibration_grasps
