"""reward_horizon: the value of a look over both arms' next two gated decisions,
diffused and discounted, without the winner's curse (``horizon_values``)."""

import dataclasses as dc

import numpy as np
import pytest
from test_arm_outlook import LEFT_OBJECT, RIGHT_CONTAINER, RIGHT_OBJECT, SIDES, _arm, _beliefs
from test_gaze_strategies import IDLE, SEARCH, TO_GRASP, TO_RELEASE, _belief, _problem

from gazedrake.arm_model.qmdp import SuccessModel
from gazedrake.control.arm_option_controller import MOVING
from gazedrake.control.policies import arm_outlook
from gazedrake.decision import gaze_values as gv
from gazedrake.decision import horizon_values as hv
from gazedrake.decision.gaze_strategies import HorizonRewardStrategy, RewardStrategy
from gazedrake.decision.strategies import strategy_entry
from gazedrake.messages import ArmOutlook
from gazedrake.perception.estimation.triangulation import pose_keys
from gazedrake.perception.memory.beliefs import BeliefSet, exact_belief
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.task_model import OPTION_MEAN_DURATIONS as D
from gazedrake.task_model import ArmPosition, HandStatus, Option

NOW = 10.0
"""The time of ``_problem``'s decisions."""

# --- the decision after the next, as the arm publishes it ------------------------------------------

T_END = 12.0
PALM = np.array([0.27, -0.12, 0.1])


@pytest.mark.parametrize("arm, beliefs, then_entity, delay", [
    # moving to its object: then the release over the container, after the grasp and the carry
    (_arm(MOVING, Option.MOVE_TO_OBJECT, RIGHT_OBJECT), (RIGHT_OBJECT, RIGHT_CONTAINER), RIGHT_CONTAINER,
     D[Option.GRASP_OBJECT] + D[Option.MOVE_TO_CONTAINER]),
    # grasping: the release after the carry
    (_arm(MOVING, Option.GRASP_OBJECT, RIGHT_OBJECT, ArmPosition.ON_OBJECT), (RIGHT_OBJECT, RIGHT_CONTAINER),
     RIGHT_CONTAINER, D[Option.MOVE_TO_CONTAINER]),
    # carrying: the next object's grasp after the release and the move
    (_arm(MOVING, Option.MOVE_TO_CONTAINER, RIGHT_CONTAINER, ArmPosition.ON_OBJECT, HandStatus.GRASPING),
     (RIGHT_OBJECT, RIGHT_CONTAINER), RIGHT_OBJECT, D[Option.RELEASE_OBJECT] + D[Option.MOVE_TO_OBJECT]),
    # releasing: the next object's grasp after the move
    (_arm(MOVING, Option.RELEASE_OBJECT, RIGHT_CONTAINER, ArmPosition.ON_CONTAINER, HandStatus.GRASPING),
     (RIGHT_OBJECT, RIGHT_CONTAINER, LEFT_OBJECT), RIGHT_OBJECT, D[Option.MOVE_TO_OBJECT]),
    # moving to its object, container never seen: no decision after it to value
    (_arm(MOVING, Option.MOVE_TO_OBJECT, RIGHT_OBJECT), (RIGHT_OBJECT,), -1, None),
])
def test_the_outlook_carries_the_gated_decision_after_the_next(arm, beliefs, then_entity, delay):
    arm = dc.replace(arm, t_end=T_END)
    outlook = arm_outlook("right", arm, _beliefs(*beliefs), SIDES, palm=PALM)
    assert outlook.decision_at == T_END and outlook.then_entity_id == then_entity
    if delay is None:
        assert outlook.then_at == np.inf
    else:
        assert outlook.then_at == pytest.approx(T_END + delay)
    assert arm_outlook("right", arm, _beliefs(*beliefs), SIDES).then_entity_id == -1  # no palm: no horizon


def test_while_carrying_the_next_object_is_the_one_nearest_the_container():
    far, near = 7, 8
    known = {RIGHT_CONTAINER: ("container", [0.24, -0.24, 0.015]), far: ("object", [0.40, -0.05, 0.02]),
             near: ("object", [0.28, -0.20, 0.02])}
    beliefs = BeliefSet(tuple(exact_belief(e, *known[e], 0.0) for e in sorted(known)), 1)
    arm = _arm(MOVING, Option.MOVE_TO_CONTAINER, RIGHT_CONTAINER, ArmPosition.ON_OBJECT, HandStatus.GRASPING)
    assert arm_outlook("right", arm, beliefs, SIDES, palm=np.array([0.40, -0.05, 0.1])).then_entity_id == near


# --- one decision's gain ------------------------------------------------------------------------------

def _decision(state=TO_GRASP, entity=5, delay=1.0):
    return hv.GatedDecision("right", state, entity, delay)


def _gains(q, model, belief, fixations, seed, sigmas=(0.0, 0.0), n=20, state=TO_GRASP):
    return hv.decision_gains(q, _decision(state, belief.entity_id), belief, fixations, model, n, SuccessModel(0.01),
                             np.random.default_rng(seed), sigmas)


def test_a_look_that_cannot_change_the_decision_is_worth_exactly_zero(q, model):
    tight = _belief(5, (0.4, -0.15), 0.0005)   # every particle within 2 mm: p = 1 whatever is seen
    fixations = np.array([tight.position3, [0.45, 0.0, 0.0], [0.4, -0.25, 0.0]])
    for seed in range(20):   # zero up to the rounding of the weights' sums
        np.testing.assert_allclose(_gains(q, model, tight, fixations, seed), 0.0, atol=1e-9)


def _seen_from(belief, fixation, times):
    """``belief`` as seen ``times`` times before from the pose of ``fixation``."""
    return dc.replace(belief, pose_sightings=((int(pose_keys(fixation[None])[0]), times),))


def _sharing(model, fraction):
    """``model`` with every cell's error a ``fraction`` shared by the sightings from one pose."""
    return ObservationModel(model.bin_edges, model.means, model.covs, model.counts, model.eye_position,
                            shared_fractions=np.full(model.n_cells, fraction))


@pytest.mark.parametrize("spread, times, shared", [(0.008, 0, 0.0), (0.005, 0, 0.5), (0.008, 2, 0.5),
                                                   (0.005, 2, 0.5), (0.005, 1, 0.3)])
def test_one_candidates_gain_is_unbiased_for_the_papers_v_p_minus_v_o(q, model, spread, times, shared):
    """A first sighting, and a look from a pose the belief was seen from
    before, which weighs less (repeat weights 0.17 to 0.55 here); the
    estimate is unbiased for eq. 5's V^p - V^o either way. At 5 mm the no-look
    choice is the grasp, whose value depends on the aim (so the look's
    better aim counts); at 8 mm it is moveToObject."""
    model = _sharing(model, shared)
    belief = _belief(5, (0.4, -0.15), spread)
    fixation = belief.position3 + np.array([0.02, 0.01, 0.0])
    belief = _seen_from(belief, fixation, times)
    fixation = fixation[None]
    assert np.all(gv.repeat_weights(belief, fixation, model) < 1.0) == (times > 0)
    estimates = [_gains(q, model, belief, fixation, seed)[0] for seed in range(400)]
    outlook = ArmOutlook("right", TO_GRASP, 5)
    current = gv.current_value(q, outlook, belief, SuccessModel(0.01))
    truth = gv.fixation_values(q, outlook, belief, fixation, model, 40000, SuccessModel(0.01), np.random.default_rng(1),
                               np.array([True]), current)[0] - current
    assert truth > 0.02
    assert abs(np.mean(estimates) - truth) < 3 * np.std(estimates) / np.sqrt(len(estimates)) + 2e-3


def test_a_look_now_is_worth_more_for_a_decision_the_belief_will_have_diffused_by(q, model):
    tight = _belief(5, (0.4, -0.15), 0.0005)
    diffusion = hv.Diffusion(std=0.004, interval=3.0, look_delay=0.75)
    sigmas = diffusion.sigmas(tight, now=NOW, delay=9.0)   # unseen since 0: 6 diffusions without, 2 after the look
    assert sigmas == pytest.approx((0.004 * np.sqrt(6), 0.004 * np.sqrt(2)))
    # without the look p is about 0.4 (move again), after it about 0.8 (grasp)
    gains = [_gains(q, model, tight, tight.position3[None], seed, sigmas)[0] for seed in range(20)]
    assert np.mean(gains) > 0.05
    # the paper's value sees the belief as it is now: nothing to gain
    outlook = ArmOutlook("right", TO_GRASP, 5)
    current = gv.current_value(q, outlook, tight, SuccessModel(0.01))
    paper = gv.fixation_values(q, outlook, tight, tight.position3[None], model, 20, SuccessModel(0.01),
                               np.random.default_rng(0), np.array([True]), current)[0]
    assert paper - current == pytest.approx(0.0, abs=1e-6)


def test_decisions_a_look_comes_too_late_for_are_not_valued():
    arm = ArmOutlook("right", TO_GRASP, 5, decision_at=NOW + 0.5, then_state=TO_RELEASE, then_entity_id=0,
                     then_at=NOW + 6.6)
    assert [(d.entity_id, d.delay) for d in hv.gated_decisions(arm, NOW, 0.75)] == [(0, pytest.approx(6.6))]
    # an idle arm decides again when the memory changes, and the decision after follows that one
    idle = dc.replace(arm, decision_at=NOW - 3.0, then_at=NOW - 3.0 + 6.12)
    assert [d.delay for d in hv.gated_decisions(idle, NOW, 0.75)] == [0.75, pytest.approx(0.75 + 6.12)]


# --- the strategy -------------------------------------------------------------------------------------

def _horizon_problem(q, model, arms, beliefs, seed=0, **kwargs):
    return _problem(q, model, arms, beliefs, seed=seed, diffusion_std=0.0, **kwargs)


def test_the_container_of_the_decision_after_the_next_is_worth_a_look(q, model):
    container = _belief(0, (0.3, -0.28), 0.015, kind="container")
    grasp = _belief(5, (0.4, -0.15), 0.0005)
    arm = ArmOutlook("right", TO_GRASP, 5, decision_at=NOW + 2.0, then_state=TO_RELEASE, then_entity_id=0,
                     then_at=NOW + 8.0)
    choice = HorizonRewardStrategy().decide(_horizon_problem(q, model, [arm], [container, grasp]))
    assert choice.values["basis"] == "value" and choice.values["look_value"] > 0.0
    assert [d[1] for d in choice.values["decisions"]] == [5, 0]
    # the paper's rule values the next decision only, which the tight belief has settled: it falls back
    paper = RewardStrategy().decide(_horizon_problem(q, model, [arm], [container, grasp]))
    assert paper.values["fallback"] == 1.0


def test_a_look_that_serves_both_arms_counts_for_both(q, model):
    right, left = _belief(5, (0.4, -0.05), 0.008), _belief(6, (0.4, 0.05), 0.008)
    arms = [ArmOutlook("right", TO_GRASP, 5, decision_at=NOW + 2.0),
            ArmOutlook("left", TO_GRASP, 6, decision_at=NOW + 2.0)]
    both = _horizon_problem(q, model, arms, [right, left])
    assert (both.sees(5) & both.sees(6)).sum() >= 2
    decisions = [d for a in arms for d in hv.gated_decisions(a, NOW, both.fixation_cycle_time)]
    diffusion = hv.Diffusion(0.0, 3.0, both.fixation_cycle_time)
    candidates = np.arange(both.candidates.shape[0])
    total = hv.look_values(both, decisions, candidates, diffusion)
    alone = _horizon_problem(q, model, arms, [right, left])   # the same draws, one decision at a time
    parts = [hv.look_values(alone, [d], candidates, diffusion) for d in decisions]
    np.testing.assert_allclose(total, parts[0] + parts[1])
    assert ((parts[0] > 0) & (parts[1] > 0)).any()


def test_with_nothing_to_gain_or_find_it_falls_back_to_the_stalest_search_point(q, model):
    arms = [ArmOutlook("right", IDLE), ArmOutlook("left", IDLE)]
    choice = HorizonRewardStrategy().decide(_horizon_problem(q, model, arms, [_belief(5, (0.4, -0.1), 0.01)],
                                                             staleness={"right": 4.0, "left": 1.0}))
    assert choice.values["basis"] == "fallback" and choice.values["candidate"] == 1 + 1


def test_an_arm_that_needs_a_search_looks_by_the_search_value(q, model):
    arms = [ArmOutlook("right", IDLE, needs_search=True), ArmOutlook("left", IDLE)]
    choice = HorizonRewardStrategy().decide(_horizon_problem(q, model, arms, [], staleness={"right": 1.0, "left": 1.0}))
    problem = _horizon_problem(q, model, arms, [])
    assert choice.values["basis"] == "search" and problem.coverage["right"][choice.search_index]


def test_it_is_registered_and_deliberates():
    entry = strategy_entry("reward_horizon")
    assert entry.strategy_class is HorizonRewardStrategy and entry.deliberates and entry.in_fig5


# --- the winner's curse -------------------------------------------------------------------------------

def _cluster_problem(q, model, seed):
    """One arm about to grasp entity 5, whose belief every candidate sees alike: many candidates of
    nearly equal true value, where a maximum over noisy estimates is biased upward."""
    target = _belief(5, (0.4, -0.15), 0.008)
    others = [_belief(10 + k, (0.4 + 0.01 * np.cos(k), -0.15 + 0.01 * np.sin(k)), 0.002) for k in range(8)]
    arm = ArmOutlook("right", TO_GRASP, 5, decision_at=NOW - 1.0)
    return _horizon_problem(q, model, [arm], [target, *others], seed=seed, search=SEARCH[:0])


def test_the_value_of_the_chosen_look_is_not_biased_upward_as_the_papers_gain_is(q, model):
    reference = _cluster_problem(q, model, 12345)
    candidates = np.arange(reference.candidates.shape[0])
    decisions = hv.gated_decisions(reference.arms[0], NOW, reference.fixation_cycle_time)
    diffusion = hv.Diffusion(0.0, 3.0, reference.fixation_cycle_time)
    true_horizon = hv.look_values(dc.replace(reference, n_observations=4000), decisions, candidates, diffusion)
    outlook, belief = reference.arms[0], reference.belief(5)
    current = gv.current_value(q, outlook, belief, reference.success)
    true_paper = gv.fixation_values(q, outlook, belief, reference.candidates, reference.model, 4000,
                                    reference.success, np.random.default_rng(7), reference.sees(5),
                                    current) - current
    horizon_error, paper_error = [], []
    for seed in range(150):
        choice = HorizonRewardStrategy().decide(_cluster_problem(q, model, seed))
        horizon_error.append(choice.values["look_value"] - true_horizon[choice.values["candidate"]])
        paper = RewardStrategy().decide(_cluster_problem(q, model, seed))
        paper_error.append(paper.values["right_gain"] - true_paper[paper.values["candidate"]])
    standard_error = np.std(horizon_error) / np.sqrt(len(horizon_error))
    paper_bias = np.mean(paper_error)
    assert paper_bias > 3 * np.std(paper_error) / np.sqrt(len(paper_error))
    assert abs(np.mean(horizon_error)) < 3 * standard_error + 0.002
    assert np.mean(horizon_error) < paper_bias / 3
