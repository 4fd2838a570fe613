"""Which goal an arm serves, by value (``policy.goal_choice: value``).

The paper's arms each run one goal; its conclusion names the extension
that lets Sprague and Ballard's comparison be made: each motor system
choosing between several goals. Every object on an arm's side is a goal
of that arm. Moving to goal ``g`` is an option of the arm's SMDP: it costs
the option's reward ``r`` (-1, section II-C), takes ``dt_g`` seconds and
ends in the grasp decision (onObject, empty, objectsOnTable), which eq. 3
values with the belief mass ``p_g`` of a grasp aimed at the belief's mean
(``qmdp.location_probability``). The expected discounted return of the
goal is therefore eq. 1's backup with eq. 3's value of the state it ends in:

    V(g) = r + gamma**dt_g * max_o [p_g Q(s', o) + (1 - p_g) min_o' Q(s', o')]
           (for the options that need the object under the palm; the others
           keep Q(s', o)),

and the arm moves to the goal of largest V(g). A goal known tightly is
worth more than one known loosely, and a goal reached sooner is worth
more by the discount. In this simulator an option's duration does not
depend on how far the palm travels (``option_execution.draw_duration``
draws it around Table II's mean), so ``dt_g`` is the same for every goal
and the choice is by ``p_g``; the module takes one duration per goal so
that a distance-dependent timing model can feed it. Ties (equal values,
e.g. every goal known exactly) go to the nearest goal, then the first:
the paper's rule where value cannot tell goals apart.

Plain numpy: no Drake, no beliefs, tested on its own.
"""

from __future__ import annotations

import numpy as np

from gazedrake.arm_model.qmdp import option_values
from gazedrake.task_model import ArmPosition, ArmState, HandStatus, TableStatus

GOAL_CHOICES = ("nearest", "value")
"""How an arm picks the object it moves to: the estimate nearest its palm
(the paper's task) or the goal of largest expected discounted return."""

ARRIVAL_STATE = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
"""The Table I state a successful moveToObject ends in: the grasp decision."""

VALUE_TIE_TOLERANCE = 1e-12
"""Values closer than this (reward units) count as equal."""


def goal_values(q: np.ndarray, p_success: np.ndarray, durations: np.ndarray, gamma: float,
                step_reward: float = -1.0) -> np.ndarray:
    """V(g) (G,) of moving to each goal: ``step_reward`` plus ``gamma**dt_g``
    times eq. 3's best value at the grasp decision with belief mass
    ``p_success[g]`` (module docstring)."""
    p = np.asarray(p_success, dtype=float).reshape(-1)
    dt = np.broadcast_to(np.asarray(durations, dtype=float), p.shape)
    best = option_values(q, ARRIVAL_STATE, p).max(axis=-1)
    return step_reward + gamma ** dt * best


def best_goal(values: np.ndarray, distances: np.ndarray) -> int:
    """Index of the goal of largest value; among goals within
    ``VALUE_TIE_TOLERANCE`` of it, the nearest (``distances``), then the first."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError("no goal to choose from")
    tied = np.flatnonzero(values >= values.max() - VALUE_TIE_TOLERANCE)
    return int(tied[np.argmin(np.asarray(distances, dtype=float)[tied])])
