"""Tests for the arm's high-level SMDP, SMDP Q-learning and value iteration."""

import dataclasses

import numpy as np
import pytest

from gazedrake.arm_model.smdp import (
    SmdpConfig,
    greedy_policy,
    learn_q,
    load_q,
    max_relative_difference,
    q_update,
    save_q,
    transition,
    value_iteration,
)
from gazedrake.task_model import (
    ALL_STATES,
    N_OPTIONS,
    N_STATES,
    OPTION_MEAN_DURATIONS,
    TERMINAL_MASK,
    ArmPosition,
    ArmState,
    HandStatus,
    Option,
    TableStatus,
)

START = ArmState(ArmPosition.OUTSIDE_TABLE, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
EXPECTED_PLAN = [
    Option.MOVE_TO_OBJECT,
    Option.GRASP_OBJECT,
    Option.MOVE_TO_CONTAINER,
    Option.RELEASE_OBJECT,
]


@pytest.fixture(scope="module")
def q_vi():
    return value_iteration(SmdpConfig())


@pytest.fixture(scope="module", params=[0, 1, 12345])
def q_learnt(request):
    return learn_q(SmdpConfig(), seed=request.param)


def rollout(q, state, max_steps=20):
    """Options taken by the greedy policy from ``state`` until termination."""
    policy = greedy_policy(q)
    options = []
    for _ in range(max_steps):
        option = policy[state.index]
        options.append(option)
        state, _, done = transition(state, option)
        if done:
            return options, state
    raise AssertionError(f"greedy policy did not terminate: {options}")


def test_state_index_round_trip_covers_all_states():
    indices = [s.index for s in ALL_STATES]
    assert indices == list(range(N_STATES))
    for i in range(N_STATES):
        assert ArmState.from_index(i).index == i
    assert N_STATES == 16 and N_OPTIONS == 5
    with pytest.raises(ValueError):
        ArmState.from_index(16)


def test_table_ii_durations():
    np.testing.assert_array_equal(OPTION_MEAN_DURATIONS, [2.65, 2.95, 3.25, 2.87, 1.0])
    assert OPTION_MEAN_DURATIONS[Option.GRASP_OBJECT] == 2.87
    assert SmdpConfig().durations == tuple(OPTION_MEAN_DURATIONS)


def test_terminal_states_are_empty_hand_and_empty_table():
    terminal = [s for s in ALL_STATES if s.is_terminal]
    assert len(terminal) == 4
    assert all(s.hand_status == HandStatus.EMPTY and s.table_status == TableStatus.EMPTY
               for s in terminal)
    assert TERMINAL_MASK.sum() == 4


@pytest.mark.parametrize(
    "state, option, expected, reward, done",
    [
        (START, Option.MOVE_TO_OBJECT,
         ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE), -1, False),
        (ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.EMPTY),
         Option.MOVE_TO_OBJECT,
         ArmState(ArmPosition.ON_TABLE, HandStatus.GRASPING, TableStatus.EMPTY), -1, False),
        (START, Option.MOVE_TO_TABLE,
         ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE), -1, False),
        (START, Option.GRASP_OBJECT, START, -2, False),
        (ArmState(ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE),
         Option.GRASP_OBJECT,
         ArmState(ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE), -2, False),
        (ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE),
         Option.GRASP_OBJECT,
         ArmState(ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE), -1, False),
        (START, Option.RELEASE_OBJECT, START, -2, False),
        (ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE),
         Option.RELEASE_OBJECT,
         ArmState(ArmPosition.ON_CONTAINER, HandStatus.EMPTY, TableStatus.EMPTY), 0, True),
        (ArmState(ArmPosition.ON_TABLE, HandStatus.GRASPING, TableStatus.EMPTY),
         Option.RELEASE_OBJECT,
         ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE), -1, False),
    ],
)
def test_transition_rules(state, option, expected, reward, done):
    assert transition(state, option) == (expected, reward, done)


def test_rewards_come_from_config():
    config = SmdpConfig(step_reward=-3.0, illegal_reward=-7.0)
    assert transition(START, Option.MOVE_TO_TABLE, config)[1] == -3.0
    assert transition(START, Option.GRASP_OBJECT, config)[1] == -7.0


def test_value_iteration_matches_hand_computed_values(q_vi):
    discount = 0.9 ** OPTION_MEAN_DURATIONS
    on_object = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
    holding = ArmState(ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    # moveToContainer then a free release: -1 + gamma^k * 0.
    assert q_vi[holding.index, Option.MOVE_TO_CONTAINER] == pytest.approx(-1.0)
    v_on_object = -1 + discount[Option.GRASP_OBJECT] * -1
    assert q_vi[on_object.index].max() == pytest.approx(v_on_object, abs=1e-9)
    assert q_vi[START.index, Option.MOVE_TO_OBJECT] == pytest.approx(
        -1 + discount[Option.MOVE_TO_OBJECT] * v_on_object, abs=1e-9)
    assert np.all(q_vi[TERMINAL_MASK] == 0)


def test_value_iteration_is_a_fixed_point(q_vi):
    config = SmdpConfig()
    for state in ALL_STATES:
        if state.is_terminal:
            continue
        for option in Option:
            nxt, r, done = transition(state, option, config)
            future = 0.0 if done else q_vi[nxt.index].max()
            backup = r + config.gamma ** config.durations[option] * future
            assert q_vi[state.index, option] == pytest.approx(backup, abs=1e-9)


def test_greedy_policy_does_the_task(q_learnt):
    options, final = rollout(q_learnt, START)
    assert options == EXPECTED_PLAN
    assert final.is_terminal


def test_learnt_q_agrees_with_value_iteration(q_learnt, q_vi):
    assert max_relative_difference(q_learnt, q_vi) < 0.01
    assert np.all(q_learnt[TERMINAL_MASK] == 0)


def test_max_relative_difference_detects_a_one_percent_error(q_vi):
    perturbed = q_vi.copy()
    perturbed[START.index, Option.MOVE_TO_TABLE] *= 1.02
    assert max_relative_difference(perturbed, q_vi) == pytest.approx(0.02)


def test_one_q_update_by_hand():
    """Eq. 1 with numbers: Q(s, o) = 0.5, reward -1, k = 2.65 s, the best
    option of the next state worth -3: 0.5 + 0.2 (-1 + 0.9^2.65 (-3) - 0.5)."""
    q = np.zeros((N_STATES, N_OPTIONS))
    q[4, 1] = 0.5
    q[7] = [-6.0, -3.0, -4.0, -3.5, -9.0]
    q_update(q, 4, 1, -1.0, 7, False, 0.2, 0.9 ** 2.65)
    assert q[4, 1] == pytest.approx(0.5 + 0.2 * (-1.0 + 0.9 ** 2.65 * -3.0 - 0.5), rel=1e-15)
    assert q[4, 1] == pytest.approx(-0.2538307, abs=1e-7)
    q_update(q, 4, 2, -2.0, 7, True, 0.2, 0.9 ** 2.65)   # done: no future
    assert q[4, 2] == pytest.approx(-0.4, rel=1e-15)


def test_learning_takes_the_first_step_of_its_first_episode_by_eq_1():
    """One episode of one option from zeros: Q(s, o) = alpha * reward, with
    s and o the draws the seed gives."""
    config = SmdpConfig(episodes=1, max_options_per_episode=1)
    rng = np.random.default_rng(3)
    starts = np.flatnonzero(~TERMINAL_MASK)
    s = int(starts[rng.integers(starts.size)])
    o = int(rng.integers(N_OPTIONS)) if rng.random() < config.epsilon else 0
    q = learn_q(config, seed=3)
    expected = np.zeros((N_STATES, N_OPTIONS))
    expected[s, o] = config.alpha * transition(ALL_STATES[s], Option(o), config)[1]
    np.testing.assert_array_equal(q, expected)


def test_same_seed_gives_identical_q():
    config = SmdpConfig(episodes=2000)
    np.testing.assert_array_equal(learn_q(config, seed=7), learn_q(config, seed=7))


def test_different_seeds_give_different_q():
    config = SmdpConfig(episodes=200)
    assert not np.array_equal(learn_q(config, seed=1), learn_q(config, seed=2))


def test_too_few_episodes_do_not_converge(q_vi):
    assert max_relative_difference(learn_q(SmdpConfig(episodes=50), seed=0), q_vi) > 0.01


def test_save_load_round_trip(tmp_path, q_vi):
    config = dataclasses.replace(SmdpConfig(), episodes=123, epsilon=0.25)
    written = save_q(tmp_path / "sub" / "policy", q_vi, config, seed=42)
    assert written.suffix == ".npz" and written.exists()
    loaded = load_q(written)
    np.testing.assert_array_equal(loaded.q, q_vi)
    assert loaded.config == config
    assert loaded.seed == 42


def test_load_rejects_other_format_version(tmp_path, q_vi):
    path = tmp_path / "bad.npz"
    np.savez(path, format_version=np.int64(99), q=q_vi, config_json=np.str_("{}"),
             seed=np.int64(0))
    with pytest.raises(ValueError, match="format"):
        load_q(path)
