"""Every strategy and perception mode runs a whole (short) trial, and the
arbiter charges decision time as configured."""

import numpy as np
import pytest
from conftest import deterministic_scenario

from gazedrake.decision.strategies import strategy_names
from gazedrake.trial import RunTrial

MOVING_STRATEGIES = [name for name in strategy_names() if name != "static"]
"""The static gaze never sees a container (the premise of
test_setup_premises: one fixation cannot serve both arms, nor, from the
table centre, either arm's container), so it cannot place anything."""


@pytest.mark.parametrize("strategy", MOVING_STRATEGIES)
def test_a_minute_with_every_strategy_places_an_object(strategy):
    scenario = deterministic_scenario(seconds_per_trial=60.0)
    scenario.arbiter.strategy = strategy
    result = RunTrial(scenario)
    assert result.summary["objects_placed"] >= 1
    assert result.summary["fixations"] >= 20


def test_oracle_perception_places_objects():
    scenario = deterministic_scenario(seconds_per_trial=60.0)
    scenario.perception.mode = "oracle"
    assert RunTrial(scenario).summary["objects_placed"] >= 3


def test_reward_decisions_are_logged_with_their_values():
    scenario = deterministic_scenario(seconds_per_trial=20.0)
    decisions = RunTrial(scenario).log.of_kind("decision")
    assert decisions
    for decision in decisions:
        values = decision["values"]
        assert values["strategy"] == "reward"
        for side in ("right", "left"):
            assert len(values[f"{side}_values"]) >= 1
            assert f"{side}_gain" in values


def test_fixed_decision_time_delays_every_command():
    scenario = deterministic_scenario(seconds_per_trial=15.0)
    scenario.arbiter.decision_time = "fixed"
    scenario.arbiter.fixed_decision_time = 0.2
    log = RunTrial(scenario).log
    decisions = log.of_kind("decision")
    starts = log.of_kind("fixation_start")
    assert all(d["decision_time"] == 0.2 for d in decisions)
    delays = [s["time"] - d["time"] for d, s in zip(decisions, starts)]
    np.testing.assert_allclose(delays, 0.21, atol=0.011)


def test_measured_decision_time_is_the_strategy_wall_time():
    scenario = deterministic_scenario(seconds_per_trial=10.0)
    scenario.arbiter.decision_time = "measured"
    decisions = RunTrial(scenario).log.of_kind("decision")
    times = [d["decision_time"] for d in decisions]
    assert all(0.0 < t < 1.0 for t in times)


@pytest.mark.parametrize("strategy, charge", [("reward", 0.5), ("random", 0.0),
                                              ("round_robin", 0.0),
                                              ("static", 0.0),
                                              ("sprague_ballard", 0.3)])
def test_paper_decision_time_charges_only_the_deliberating_strategies(
        strategy, charge):
    """Section III: reward takes about 0.5 s a decision, the baselines
    decide almost instantly; Sprague and Ballard's gaze is charged its own
    300 ms fixation."""
    scenario = deterministic_scenario(seconds_per_trial=10.0)
    scenario.arbiter.strategy = strategy
    scenario.arbiter.decision_time = "paper"
    decisions = RunTrial(scenario).log.of_kind("decision")
    assert decisions
    assert all(d["decision_time"] == charge for d in decisions)


@pytest.mark.parametrize("mode", ["zero", "fixed"])
def test_sprague_and_ballards_dwell_is_charged_only_as_its_paper_decision_time(mode):
    """Under "zero" and "fixed" every strategy is charged alike, so that no
    comparison is confounded by one strategy's dwell."""
    scenario = deterministic_scenario(seconds_per_trial=10.0)
    scenario.arbiter.strategy = "sprague_ballard"
    scenario.arbiter.decision_time = mode
    if mode == "fixed":
        scenario.arbiter.fixed_decision_time = 0.1
    decisions = RunTrial(scenario).log.of_kind("decision")
    assert decisions
    assert all(d["decision_time"] == (0.0 if mode == "zero" else 0.1) for d in decisions)


def test_the_static_gaze_only_looks_at_the_table_centre():
    scenario = deterministic_scenario(seconds_per_trial=20.0)
    scenario.arbiter.strategy = "static"
    result = RunTrial(scenario)
    points = [d["point"] for d in result.log.of_kind("decision")]
    assert len(points) >= 10
    centre = [*scenario.table.centre_xy, 0.02]
    np.testing.assert_allclose(points, np.tile(centre, (len(points), 1)), atol=1e-9)
