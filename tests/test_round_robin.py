"""Round robin is the paper's loop through the entities in memory: the one
after the last visited, by id, whatever was added or removed since."""

import numpy as np
from test_gaze_strategies import IDLE, SEARCH, _belief, _problem

from gazedrake.decision.gaze_strategies import SEARCH_LOOP_START, RoundRobinStrategy
from gazedrake.messages import ArmOutlook

ARMS = [ArmOutlook("right", IDLE)]


def _visits(q, model, memories):
    """Entity visited at each decision, the memory of decision k being ``memories[k]`` (entity ids)."""
    visited, last = [], -1
    for k, ids in enumerate(memories):
        beliefs = [_belief(i, (0.3 + 0.02 * i, 0.01 * i), 0.01) for i in ids]
        choice = RoundRobinStrategy().decide(_problem(q, model, ARMS, beliefs, search=SEARCH[:2],
                                                      decision_count=k, last_visited=last))
        visited.append(choice.entity_id)
        last = choice.loop_key
    return visited


def test_an_entity_removed_behind_the_loop_does_not_make_it_repeat_one(q, model):
    # 2 and 3 visited, then 2 leaves: the next is 4 (the decision count modulo 2 would give 3 again)
    assert _visits(q, model, [[2, 3, 4], [2, 3, 4], [3, 4], [3, 4]]) == [2, 3, 4, 3]


def test_an_entity_added_behind_the_loop_does_not_make_it_skip_one(q, model):
    # 2 and 5 visited, then 3 arrives: the next is 7 (the decision count modulo 4 would give 5 again),
    # and 3 comes in its turn once the loop wraps
    assert _visits(q, model, [[2, 5, 7], [2, 5, 7], [2, 3, 5, 7], [2, 3, 5, 7], [2, 3, 5, 7]]) == [2, 5, 7, 2, 3]


def test_an_entity_added_ahead_of_the_loop_is_visited_in_its_turn(q, model):
    assert _visits(q, model, [[2, 9], [2, 9], [2, 9]] + [[2, 4, 9]] * 3) == [2, 9, 2, 4, 9, 2]


def test_search_points_follow_every_entity_in_a_fixed_order(q, model):
    beliefs = [_belief(5, (0.35, 0.2), 0.01)]
    arms = [ArmOutlook("right", IDLE, needs_search=True), ArmOutlook("left", IDLE)]
    problem = _problem(q, model, arms, beliefs)
    covering = np.flatnonzero(problem.coverage["right"])
    choice = RoundRobinStrategy().decide(_problem(q, model, arms, beliefs, last_visited=5))
    assert choice.entity_id == -1 and choice.search_index == covering[0]
    assert choice.loop_key == SEARCH_LOOP_START + covering[0]
    after_last = RoundRobinStrategy().decide(_problem(q, model, arms, beliefs,
                                                      last_visited=SEARCH_LOOP_START + covering[-1]))
    assert after_last.entity_id == 5
