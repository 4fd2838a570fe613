"""The Gymnasium environment (``rl.environment``): one step is one gaze
decision of a whole trial, the trial the same as a gaze strategy making
the same choices runs; and a policy on its observations runs as a gaze
strategy (``decision.policy_strategy``)."""

import dataclasses as dc
import gc
import multiprocessing
import os
import threading
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gazedrake.decision.gaze_strategies import RewardStrategy, RoundRobinStrategy
from gazedrake.decision.policy_strategy import PolicyStrategy
from gazedrake.decision.strategies import StrategyEntry, registered_strategy
from gazedrake.event_clock import EventClock
from gazedrake.rl.environment import ENV_ID
from gazedrake.trial import StartTrial, TrialSummary

SHORT = 30.0
"""Seconds of the tests' episodes: a few dozen decisions, objects placed."""


def _make(**options):
    return gymnasium.make(ENV_ID, duration=SHORT, **options)


def _random_actions(env, seed, rng_seed=0, *, observed=None):
    """Plays one episode of ``seed`` with uniformly random valid actions;
    returns (actions, rewards, observations), the first observation the
    reset's, and calls ``observed(observation, info)`` at every decision."""
    rng = np.random.default_rng(rng_seed)
    observation, info = env.reset(seed=seed)
    actions, rewards, observations = [], [], [observation]
    terminated = truncated = False
    while not (terminated or truncated):
        if observed is not None:
            observed(observation, info)
        actions.append(int(rng.choice(np.flatnonzero(info["action_mask"]))))
        observation, reward, terminated, truncated, info = env.step(actions[-1])
        rewards.append(reward)
        observations.append(observation)
    return actions, rewards, observations


def _with_strategy(scenario, strategy):
    """An episode's scenario with ``strategy`` deciding instead of the
    environment's agent."""
    return dc.replace(scenario, arbiter=dc.replace(scenario.arbiter, strategy=strategy))


def _trial(scenario):
    """A trial of ``scenario`` without ``RunTrial``'s kernel warm-up (which
    would run the strategy in a throwaway trial first): its summary and
    decisions."""
    station, simulator = StartTrial(scenario)
    context = simulator.get_context()
    try:
        EventClock(simulator).AdvanceTo(scenario.task.seconds_per_trial)
        return TrialSummary(station, context, scenario.task.seconds_per_trial), _decisions(station.log(context))
    finally:
        station.log(context).close()


def _decisions(log):
    """Each decision's time, entity and fixation point (not its values,
    which name the strategy)."""
    return [(d["time"], d["entity"], d["point"]) for d in log.of_kind("decision")]


def test_the_registered_environment_passes_gymnasiums_checker():
    env = _make()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_random_masked_actions_run_the_trial_to_its_end_and_earn_the_objects_placed():
    env = _make()
    masks = []

    def keep_masks(observation, info):
        masks.append((info["action_mask"], env.unwrapped.action_masks()))

    actions, rewards, observations = _random_actions(env, seed=3, observed=keep_masks)
    summary = env.unwrapped.trial_summary()
    assert summary["duration"] == SHORT
    assert len(actions) == env.unwrapped.trial_log().count("decision") >= 20
    assert all(reward >= 0 and reward == int(reward) for reward in rewards)
    assert sum(rewards) == summary["objects_placed"] >= 1
    assert all(env.observation_space.contains(observation) for observation in observations)
    assert all(np.array_equal(in_info.astype(bool), masked) for in_info, masked in masks)
    with pytest.raises(RuntimeError, match="ended"):
        env.step(actions[-1])
    env.close()


def test_the_mask_holds_the_decisions_candidates_and_the_observation_their_beliefs():
    env = _make()
    checked = []

    def check(observation, info):
        problem = env.unwrapped.decision_problem
        entity_slots = observation["entities"].shape[0]
        filled = info["action_mask"][:entity_slots].astype(bool)
        assert info["action_mask"][entity_slots:].all()
        np.testing.assert_array_equal(filled, observation["entities"][:, 0] == 1)
        believed = sorted((np.float32(b.mean[0]), np.float32(b.mean[1])) for b in problem.beliefs)
        assert sorted(map(tuple, observation["entities"][filled, 2:4])) == believed
        checked.append(len(believed))

    _random_actions(env, seed=4, observed=check)
    env.close()
    assert max(checked) >= 3


def test_the_same_seed_and_actions_give_bit_identical_episodes_and_another_seed_another():
    env = _make()
    actions, rewards, observations = _random_actions(env, seed=7)
    replayed_observation, _ = env.reset(seed=7)
    replay = [replayed_observation]
    replayed_rewards = []
    for action in actions:
        observation, reward, *_ = env.step(action)
        replay.append(observation)
        replayed_rewards.append(reward)
    assert replayed_rewards == rewards
    for first, second in zip(observations, replay, strict=True):
        for key in first:
            np.testing.assert_array_equal(first[key], second[key])
    env.reset(seed=8)   # nothing is seen before the first decision, so its observation is every seed's
    other, *_ = env.step(actions[0])
    env.close()
    assert not all(np.array_equal(other[key], observations[1][key]) for key in other)


@pytest.mark.parametrize("strategy", [RoundRobinStrategy, RewardStrategy], ids=["round_robin", "reward"])
def test_an_episode_driven_by_a_strategys_choices_is_that_strategys_own_trial(strategy):
    env = _make()
    env.reset(seed=5)
    terminated = False
    while not terminated:
        choice = strategy().decide(env.unwrapped.decision_problem)
        _, _, terminated, _, _ = env.step(env.unwrapped.action_for(choice))
    driven = env.unwrapped.trial_summary(), _decisions(env.unwrapped.trial_log())
    name = {RoundRobinStrategy: "round_robin", RewardStrategy: "reward"}[strategy]
    own_summary, own_decisions = _trial(_with_strategy(env.unwrapped.trial_scenario, name))
    env.close()
    assert driven[1] == own_decisions
    assert driven[0] == own_summary
    assert own_summary["objects_placed"] >= 1


def test_a_policy_on_the_observations_runs_as_a_strategy_the_trial_of_its_episode():
    env = _make()
    seen = []
    actions, _, _ = _random_actions(env, seed=6, observed=lambda observation, info: seen.append(observation))
    episode = env.unwrapped.trial_summary(), _decisions(env.unwrapped.trial_log())
    scenario = env.unwrapped.trial_scenario
    env.close()
    posed = []

    def replay(observation, mask):
        posed.append(observation)
        assert mask[actions[len(posed) - 1]]
        return actions[len(posed) - 1]

    entry = StrategyEntry("replayed_policy", PolicyStrategy, "the episode's actions again",
                          parameters={"policy": replay, "duration": SHORT})
    with registered_strategy(entry):
        assert _trial(_with_strategy(scenario, entry.name)) == episode
    assert len(posed) == len(seen)
    for ours, theirs in zip(posed, seen):
        for key in ours:
            np.testing.assert_array_equal(ours[key], theirs[key])


def test_a_policy_strategy_refuses_a_masked_action():
    env = _make()
    env.reset(seed=0)
    scenario = env.unwrapped.trial_scenario
    env.close()
    entry = StrategyEntry("masked_policy", PolicyStrategy, "an empty entity slot",
                          parameters={"policy": lambda observation, mask: int(np.flatnonzero(mask == 0)[-1])})
    with registered_strategy(entry), pytest.raises(ValueError, match="is masked out"):
        _trial(_with_strategy(scenario, entry.name))


@pytest.mark.parametrize("action, message", [
    ("unfilled", r"action {} is masked out"),
    (17, r"action 17 is outside \[0, 17\)"),
    (-1, r"action -1 is outside"),
    (1.5, r"an action is a whole number"),
])
def test_an_invalid_action_is_refused_naming_it(action, message):
    env = _make()
    _, info = env.reset(seed=0)
    if action == "unfilled":
        action = int(np.flatnonzero(info["action_mask"] == 0)[-1])
    with pytest.raises(ValueError, match=message.format(action)):
        env.step(action)
    env.step(int(np.flatnonzero(info["action_mask"])[0]))   # the refused action left the episode as it was
    env.close()


@pytest.mark.parametrize("options, named", [
    ({"duration": -1.0}, "duration"),
    ({"duration": "300"}, "duration"),
    ({"decision_time": "measured"}, "decision_time"),
    ({"decision_time": "slow"}, "decision_time"),
    ({"detector": "x-ray"}, "detector"),
    ({"grasp_sensitivity": "1 cm"}, "grasp_sensitivity"),
    ({"grasp_sensitivity": -0.01}, "grasp_sensitivity"),
    ({"object_slots": 0}, "object_slots"),
    ({"overrides": [3]}, "overrides"),
])
def test_a_bad_option_is_refused_naming_it(options, named):
    with pytest.raises(ValueError, match=named):
        gymnasium.make(ENV_ID, **options)


def test_reset_refuses_a_bad_seed_and_options():
    env = _make()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options={"duration": 10.0})
    env.close()


def test_the_options_reach_the_trial():
    env = _make(decision_time="fixed", grasp_sensitivity=0.02, detector="projection",
                overrides="arbiter: {fixed_decision_time: 0.25}")
    env.reset(seed=1)
    _, _, _, _, info = env.step(12)
    scenario = env.unwrapped.trial_scenario
    env.close()
    assert scenario.task.grasp_sensitivity == 0.02 and scenario.task.seconds_per_trial == SHORT
    assert scenario.arbiter.decision_time == "fixed" and scenario.random_seed == 1
    assert scenario.arbiter.fixed_decision_time == 0.25 and info["elapsed"] > 0.25


def test_close_leaves_no_thread_process_or_open_file():
    gc.collect()
    threads, files = set(threading.enumerate()), _open_files()
    env = _make()
    _random_actions(env, seed=2)
    env.close()
    gc.collect()
    assert set(threading.enumerate()) == threads
    assert multiprocessing.active_children() == []
    assert _open_files() <= files


def _open_files() -> set:
    """The paths of this process's open file descriptors (Linux)."""
    fds = os.listdir("/proc/self/fd")
    return {os.path.realpath(f"/proc/self/fd/{fd}") for fd in fds if os.path.exists(f"/proc/self/fd/{fd}")}
