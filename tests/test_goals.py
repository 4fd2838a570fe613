"""Arms that choose among goals (issue 19): goal choice by value, Sprague
and Ballard's loss from uncertainty and their gaze strategy, the single-arm
task, and the default task unchanged."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import deterministic_scenario

from gazedrake.arm_model import goal_values
from gazedrake.arm_model.qmdp import ArmModel, SuccessModel
from gazedrake.control.arm_option_controller import IDLE, ArmControllerState
from gazedrake.control.policies import QmdpPolicy, SideAssignment, ValueGoals, arm_outlook
from gazedrake.decision import sprague_ballard
from gazedrake.decision.gaze_strategies import GazeProblem, SpragueBallardStrategy, module_losses
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.perception.memory.particle_filter import EntityBelief
from gazedrake.task_model import N_OPTIONS, N_STATES, ArmPosition, HandStatus, Option, TableStatus
from gazedrake.trial import RunTrial

GAMMA, MOVE = 0.9, 2.65
SUCCESS = SuccessModel(sensitivity=0.01)


def _q_table():
    """Q-values where the grasp decision's row is, by option: moveToObject
    -3, moveToTable -3.5, moveToContainer -3.5, graspObject -1,
    releaseObject -5 (the row's minimum: a failed grasp is worth -5); the
    release decision's row: releaseObject -1, the rest -2 and -6."""
    q = np.full((N_STATES, N_OPTIONS), -4.0)
    grasp = goal_values.ARRIVAL_STATE.index
    q[grasp] = [-3.0, -3.5, -3.5, -1.0, -5.0]
    release = sprague_ballard.RELEASE_STATE.index
    q[release] = [-2.0, -2.0, -2.0, -6.0, -1.0]
    return q


Q = _q_table()


def _object(entity_id, centre, inside, n=200):
    """An object belief of ``n`` equal particles: a share ``inside`` of
    them at ``centre``, the rest 5 cm either side of it in x (as many on
    each), so the mean is ``centre`` and a grasp aimed there succeeds
    with mass ``inside``."""
    n_in = int(round(inside * n))
    offsets = np.zeros((n, 2))
    offsets[n_in::2, 0] = 0.05
    offsets[n_in + 1::2, 0] = -0.05
    return EntityBelief(entity_id, "object", 0.02, np.asarray(centre, dtype=float) + offsets,
                        np.full(n, 1.0 / n), 0.0, 0.0)


def test_goal_values_by_hand():
    """V(g) = -1 + 0.9**2.65 * max_o eq. 3 at the grasp decision: with
    p = 1 the grasp is worth -1; with p = 0.3 it is 0.3 * -1 + 0.7 * -5 =
    -3.8, below moveToObject's -3."""
    values = goal_values.goal_values(Q, np.array([0.3, 1.0]), np.array([MOVE, MOVE]), GAMMA)
    discount = GAMMA ** MOVE
    np.testing.assert_allclose(values, [-1 - 3.0 * discount, -1 - 1.0 * discount], rtol=0, atol=1e-12)
    # a longer move is discounted more: p = 0.9 at 2.65 s vs 5 s
    slow = goal_values.goal_values(Q, np.array([0.9, 0.9]), np.array([MOVE, 5.0]), GAMMA)
    expected = -1 + GAMMA ** np.array([MOVE, 5.0]) * (0.9 * -1 + 0.1 * -5)
    np.testing.assert_allclose(slow, expected, rtol=0, atol=1e-12)


def test_best_goal_takes_the_largest_value_and_breaks_ties_by_distance():
    assert goal_values.best_goal(np.array([-3.0, -2.0]), np.array([0.05, 0.20])) == 1
    assert goal_values.best_goal(np.array([-2.0, -2.0]), np.array([0.20, 0.05])) == 1
    assert goal_values.best_goal(np.array([-2.0, -2.0]), np.array([0.05, 0.05])) == 0
    with pytest.raises(ValueError):
        goal_values.best_goal(np.array([]), np.array([]))


@pytest.fixture
def near_wide_far_tight():
    """From a palm at (0.27, -0.05): a near object (3 cm) of which a grasp
    at its mean succeeds with mass 0.3, a far one (12 cm) known exactly."""
    near = _object(5, (0.27, -0.08), inside=0.3)
    far = _object(6, (0.27, -0.17), inside=1.0)
    return BeliefSet((near, far), 1), np.array([0.27, -0.05, 0.1])


def _sides(value: bool):
    goals = ValueGoals(model=ArmModel(q=Q, discount=GAMMA, success=SUCCESS), move_duration=MOVE) if value else None
    return SideAssignment(table_centre_y=0.0, container_ids={"right": 0, "left": 1}, value_goals=goals)


def test_value_goal_choice_takes_the_tight_far_object_over_the_wide_near_one(near_wide_far_tight):
    beliefs, palm = near_wide_far_tight
    assert _sides(value=False).goal(beliefs, "right", palm).entity_id == 5
    assert _sides(value=True).goal(beliefs, "right", palm).entity_id == 6
    values = _sides(value=True)._value_goals.values(list(beliefs.entities))
    discount = GAMMA ** MOVE
    np.testing.assert_allclose(values, [-1 - 3.0 * discount, -1 - 1.0 * discount], atol=1e-12)


def test_the_policy_and_its_outlook_take_the_same_goal(near_wide_far_tight):
    """The arm moves to the goal its outlook predicts, the one the gaze
    strategies value (``then_entity_id`` after a release; the arm's own
    choice when idle on the table)."""
    beliefs, palm = near_wide_far_tight
    for value, expected in ((False, 5), (True, 6)):
        sides = _sides(value)
        policy = QmdpPolicy(model=ArmModel(q=Q, discount=GAMMA, success=SUCCESS), sides=sides)
        arm = ArmControllerState(phase=IDLE, arm_position=ArmPosition.ON_TABLE, hand_status=HandStatus.EMPTY)
        assert policy.choose("right", arm, beliefs, palm) == (Option.MOVE_TO_OBJECT, expected)
        outlook = arm_outlook("right", arm, beliefs, sides, palm)
        assert outlook.then_entity_id == expected


def test_a_grasp_takes_the_object_under_the_hand_whatever_the_goal_choice():
    """On the wide object with mass 0.75 under the aim the arm grasps it
    (-2 > -3), though a goal known exactly is worth more: the goal choice
    picks where to move, not what to grasp."""
    under = _object(5, (0.27, -0.08), inside=0.75)
    exact = _object(6, (0.27, -0.17), inside=1.0)
    beliefs = BeliefSet((under, exact), 1)
    arm = ArmControllerState(phase=IDLE, target_id=5, arm_position=ArmPosition.ON_OBJECT,
                             hand_status=HandStatus.EMPTY)
    for value in (False, True):
        policy = QmdpPolicy(model=ArmModel(q=Q, discount=GAMMA, success=SUCCESS), sides=_sides(value))
        assert policy.choose("right", arm, beliefs, np.array([0.27, -0.08, 0.1])) == (Option.GRASP_OBJECT, 5)


def test_sprague_ballard_loss_by_hand():
    """Grasp decision, no reach error, p_true = 1, best value on the truth
    -1. With mass 0.75 under the aim the arm grasps (0.75 * -1 + 0.25 * -5
    = -2 > -3): the particles off the aim lose 4, so the loss is 1. With
    mass 0.25 it moves again (-3 > -4): every particle loses 2."""
    for inside, expected in ((0.75, 1.0), (0.25, 2.0)):
        belief = _object(5, (0.27, -0.1), inside=inside)
        loss = sprague_ballard.module_loss(Q, sprague_ballard.GRASP_STATE, belief.particles,
                                           belief.weights, "object", SUCCESS)
        assert loss == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("kind, reach_error", [("object", 0.0), ("object", 0.003), ("container", 0.003)])
def test_sprague_ballard_loss_is_zero_when_the_belief_is_exact(kind, reach_error):
    particles = np.tile([0.27, -0.1], (50, 1))
    success = SuccessModel(sensitivity=0.01, reach_error_std=reach_error)
    loss = sprague_ballard.module_loss(Q, sprague_ballard.acting_state(kind), particles, np.full(50, 0.02),
                                       kind, success)
    assert loss == 0.0


def test_sprague_ballard_loss_grows_with_the_spread():
    rng = np.random.default_rng(0)
    success = SuccessModel(sensitivity=0.01, reach_error_std=0.003)
    losses = [sprague_ballard.module_loss(Q, sprague_ballard.GRASP_STATE,
                                          [0.27, -0.1] + spread * rng.standard_normal((500, 2)),
                                          np.full(500, 1 / 500), "object", success)
              for spread in (0.001, 0.005, 0.02)]
    assert 0.0 <= losses[0] < losses[1] < losses[2]


def _sb_problem(beliefs, arms):
    region = np.column_stack([np.full(16, 0.27), np.linspace(-0.16, -0.04, 16), np.zeros(16)])
    regions = {"right": region, "left": region * [1, -1, 1]}
    return GazeProblem(time=5.0, arms=tuple(arms), beliefs=tuple(beliefs),
                       search_points=np.array([[0.27, 0.0, 0.02]]),
                       spawn_staleness={side: np.zeros(16) for side in regions}, spawn_regions=regions,
                       container_views={"right": np.zeros(1, bool), "left": np.zeros(1, bool)},
                       eye_position=np.array([0.06, -0.03, 0.34]), q=Q, model=None,
                       rng=np.random.default_rng(0), success=SUCCESS, fov_y_deg=50.0, aspect=320 / 240,
                       n_observations=20, fixation_cycle_time=0.75, diffusion_std=0.01, unseen_interval=3.0)


def test_sprague_ballard_looks_at_the_module_of_largest_loss():
    """One module per goal of each working arm (objects by the side of the
    centre line, each arm's own container); the eyes go to the largest
    loss's belief mean. A resting arm's side is no one's."""
    right_arm = ArmOutlook("right", goal_values.ARRIVAL_STATE, entity_id=5)
    left_arm = ArmOutlook("left", goal_values.ARRIVAL_STATE, entity_id=7)
    beliefs = [_object(5, (0.27, -0.1), inside=0.75), _object(6, (0.27, -0.15), inside=1.0),
               _object(7, (0.27, 0.1), inside=0.25)]
    problem = _sb_problem(beliefs, [right_arm, left_arm])
    assert [(side, entity) for side, entity, _ in module_losses(problem)] == [("right", 5), ("right", 6),
                                                                                ("left", 7)]
    choice = SpragueBallardStrategy().decide(problem)
    assert choice.entity_id == 7 and choice.values["basis"] == "value"
    np.testing.assert_allclose(choice.point[:2], [0.27, 0.1], atol=1e-12)
    alone = SpragueBallardStrategy().decide(_sb_problem(beliefs, [right_arm]))
    assert alone.entity_id == 5


def test_the_single_arm_task_runs_end_to_end():
    """One arm at rest, the other working its side's objects, which appear
    on its side only, goals chosen by value, Sprague and Ballard's gaze."""
    scenario = deterministic_scenario(seconds_per_trial=40.0, working_arms=["right"])
    scenario.perception.detector = "projection"
    scenario.policy.goal_choice = "value"
    scenario.arbiter.strategy = "sprague_ballard"
    result = RunTrial(scenario)
    options = result.log.of_kind("option_start")
    assert options and {o["arm"] for o in options} == {"right"}
    assert result.summary["objects_placed"] >= 1
    spawns = result.log.of_kind("spawn")
    assert spawns and {s["side"] for s in spawns} == {"right"}
    decisions = result.log.of_kind("decision")
    assert decisions
    moves = [o for o in options if o["option"] == "moveToObject"]
    assert moves and all("nearest_goal" in o for o in moves)


def test_goal_choice_and_working_arms_are_checked():
    from gazedrake.scenario import ScenarioError, ValidateScenario
    for field, value in (("goal_choice", "farthest"),):
        scenario = deterministic_scenario()
        setattr(scenario.policy, field, value)
        with pytest.raises(ScenarioError, match="policy.goal_choice"):
            ValidateScenario(scenario)
    for arms in ([], ["right", "right"], ["middle"]):
        scenario = deterministic_scenario(working_arms=arms)
        with pytest.raises(ScenarioError, match="task.working_arms"):
            ValidateScenario(scenario)
    scenario = deterministic_scenario()
    scenario.arbiter.sprague_ballard_fixation_time = -0.1
    with pytest.raises(ScenarioError, match="sprague_ballard_fixation_time"):
        ValidateScenario(scenario)


def test_a_resting_arm_publishes_that_it_is_not_at_work():
    from gazedrake.control.policies import RestingPolicy
    arm = ArmControllerState()
    assert RestingPolicy.choose("left", arm, BeliefSet(), np.zeros(3)) is None
    outlook = RestingPolicy.outlook("left", arm, BeliefSet())
    assert not outlook.working and outlook.entity_id == -1 and not outlook.needs_search
    assert outlook.state.table_status == TableStatus.EMPTY


def test_the_goals_grid_pairs_every_strategy_task_and_sensitivity():
    from gazedrake.experiment import specs
    built = specs.ConditionGrid(trials=3, base_seed=10, duration=5.0).goals()
    assert len(built) == len(specs.GOALS_STRATEGIES) * len(specs.GOALS_TASKS) * 2 * 3
    groups = {}
    for spec in built:
        groups.setdefault((spec.level, spec.sensitivity, spec.condition), []).append(spec.seed)
    assert len(groups) == len(specs.GOALS_STRATEGIES) * len(specs.GOALS_TASKS) * 2
    assert all(seeds == [10, 11, 12] for seeds in groups.values())
    assert {s.condition for s in built} == set(specs.GOALS_STRATEGIES)
    for level in specs.GOALS_TASKS:
        spec = next(s for s in built if s.level == level and s.condition == "sprague_ballard")
        scenario = specs.build_scenario(spec)
        choice, arms = specs.goal_level_parts(level)
        assert scenario.policy.goal_choice == choice
        assert scenario.task.working_arms == (["right"] if arms == "right arm alone" else ["right", "left"])
        assert scenario.arbiter.decision_time == "paper"
        assert scenario.arbiter.strategy == "sprague_ballard"


def test_the_goals_summary_tests_value_against_nearest_goals(tmp_path):
    """Synthetic trials in which reward places one object more with value
    goals than with nearest goals in every trial: the summary's own
    section finds that difference, pair by pair."""
    from gazedrake.experiment import specs, studies
    rows = [{"condition": s, "strategy": s, "sensitivity": 0.01, "seed": k, "factor": specs.GOALS_FACTOR,
             "level": level, "status": "ok",
             "objects_placed": 5 + k % 3 + (1 if s == "reward" and level.startswith("value") else 0)}
            for level in specs.GOALS_TASKS for s in specs.GOALS_STRATEGIES for k in range(6)]
    paths = studies.write_goals(rows, tmp_path, "synthetic")
    assert sorted(p.name for p in paths) == sorted(
        "objects_placed_" + "_".join(level.replace(",", "").split()) + ".png" for level in specs.GOALS_TASKS)
    summary = (tmp_path / "summary.md").read_text()
    assert "| arms | both arms | 1 | reward, value goals vs reward, nearest goals | 6 | 1.00 |" in summary
    assert "| arms | right arm alone | 1 | random, value goals vs random, nearest goals | 6 | 0.00 |" in summary
    assert "sprague_ballard vs round_robin" in summary
    assert (tmp_path / "results.csv").read_text().count("\n") == len(rows) + 1


def test_a_resting_arm_and_its_spawn_region_are_left_out_of_the_gaze_problem():
    from gazedrake.decision.arbiter import DecisionInputs
    from gazedrake.decision.strategies import ProblemStrategy
    from gazedrake.messages import GazeState
    from gazedrake.scenario import Scenario
    regions = {"right": np.zeros((16, 3)), "left": np.ones((16, 3))}
    views = {"right": np.zeros(1, bool), "left": np.zeros(1, bool)}
    scenario = Scenario()
    scenario.arbiter.strategy = "sprague_ballard"
    setting = dict(scenario=scenario, arm=ArmModel(q=Q, discount=GAMMA, success=SUCCESS), model=None,
                   search_points=np.zeros((1, 3)), spawn_regions=regions, container_views=views)
    arms = {"right": ArmOutlook("right"), "left": ArmOutlook("left", working=False)}
    inputs = DecisionInputs(time=1.0, decision_count=0, beliefs=BeliefSet(), arms=arms, gaze=GazeState(),
                            eye_position=np.zeros(3),
                            spawn_unseen={"right": np.zeros(16), "left": np.full(16, 5.0)})
    problem = ProblemStrategy(**setting).problem(inputs)
    assert [a.side for a in problem.arms] == ["right"]
    assert set(problem.spawn_regions) == {"right"} and set(problem.spawn_staleness) == {"right"}
    both = ProblemStrategy(**setting).problem(
        dataclasses.replace(inputs, arms={**arms, "left": ArmOutlook("left")}))
    assert [a.side for a in both.arms] == ["right", "left"] and set(both.spawn_regions) == {"right", "left"}


def _move(time, arm, target, nearest):
    return {"time": time, "event": "option_start", "arm": arm, "option": "moveToObject",
            "target": target, "nearest_goal": nearest}


def _start(time, arm, option):
    return {"time": time, "event": "option_start", "arm": arm, "option": option}


def test_goal_choices_count_changed_moves_and_the_grasps_after_them():
    """Right: a changed move, then a grasp that holds; a second changed
    move given up for another move (no grasp). Left: an unchanged move, a
    grasp that fails. A move of the nearest-goals log (no nearest_goal)
    is not counted."""
    from gazedrake.experiment.goal_choices import trial_goal_choices
    events = [_move(0.0, "right", 7, 5), _move(0.0, "left", 3, 3),
              _start(2.0, "right", "graspObject"), _start(2.0, "left", "graspObject"),
              {"time": 3.0, "event": "grasp", "arm": "left", "success": False},
              {"time": 3.5, "event": "grasp", "arm": "right", "success": True},
              _move(5.0, "right", 8, 6), _move(6.0, "right", 6, 6),
              {"time": 7.0, "event": "option_start", "arm": "left", "option": "moveToObject", "target": 9}]
    assert trial_goal_choices(events) == {"moves": 4, "changed": 2, "changed_grasps": 1, "changed_held": 1,
                                          "same_grasps": 1, "same_held": 0}


def test_goal_choices_read_a_value_goal_trial_log():
    """The counter on the event log of a real value-goal trial: every move
    counted, and no more grasps after moves, nor grasps held, than the
    trial's (a grasp retried after a failed one follows no move)."""
    from gazedrake.experiment.goal_choices import trial_goal_choices
    scenario = deterministic_scenario(seconds_per_trial=40.0, working_arms=["right"])
    scenario.perception.detector = "projection"
    scenario.policy.goal_choice = "value"
    result = RunTrial(scenario)
    counts = trial_goal_choices(result.log.events)
    moves = [o for o in result.log.of_kind("option_start") if o["option"] == "moveToObject"]
    grasps = result.log.of_kind("grasp")
    assert counts["moves"] == len(moves) > 0
    assert counts["changed"] == sum(m["target"] != m["nearest_goal"] for m in moves)
    assert 0 < counts["changed_grasps"] + counts["same_grasps"] <= len(grasps) + 1
    assert counts["changed_held"] + counts["same_held"] <= sum(g["success"] for g in grasps)


def test_the_goals_summary_counts_changed_goals_from_the_trial_logs(tmp_path):
    """With the logs at hand the summary gains a line per value-goal
    condition (nearest-goal conditions have no nearest_goal to compare)."""
    import gzip

    from gazedrake.experiment import specs, studies
    logs = tmp_path / "logs"
    logs.mkdir()
    rows = []
    for level in ("nearest goals, both arms", "value goals, both arms"):
        for k in range(2):
            spec_id = f"{level[:5]}{k}"
            events = [_move(0.0, "right", 7, 5 + 2 * k), _start(2.0, "right", "graspObject"),
                      {"time": 3.0, "event": "grasp", "arm": "right", "success": True}]
            (logs / f"{spec_id}.json.gz").write_bytes(gzip.compress(json.dumps({"events": events}).encode()))
            rows.append({"condition": "reward", "strategy": "reward", "sensitivity": 0.01, "seed": k,
                         "factor": specs.GOALS_FACTOR, "level": level, "status": "ok", "spec_id": spec_id,
                         "objects_placed": 5 + k, "duration": 300.0})
    studies.write_goals(rows, tmp_path / "results", "synthetic", log_dir=logs)
    summary = (tmp_path / "results" / "summary.md").read_text()
    assert "| value goals, both arms, reward, 1 cm | 1/2 (50%) | 1/1 (100%) | 1/1 (100%) |" in summary
    changes = summary.split("How often value changes the goal")[1].split("Stalled arms")[0]
    assert "| nearest goals" not in changes
