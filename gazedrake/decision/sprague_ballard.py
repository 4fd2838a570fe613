"""Sprague and Ballard's loss from uncertainty (NIPS 2003, "Eye movements
for reward maximization"), for the arms of the table task.

Their agent runs several behaviours at once, one per goal, each with its own
Q-values over its own state variable, which a Kalman filter estimates; every
300 ms one visual routine runs, and it is the one of the behaviour that
expects to lose the most reward from its uncertainty:

    loss_b = E_{s ~ belief_b} [ max_a Q_b(s, a) - Q_b(s, a_E) ],

where a_E is the action chosen on the estimate: the expected value of
acting on the true state minus that of acting on the estimate. A look is
assumed to make the behaviour's state known exactly.

Here a behaviour ("module") is one goal of one arm: an object on its side or
its container, in the Table I state in which the arm acts on it (the grasp
decision for an object, the release decision for the container). The state
variable is the goal's location; the belief is its particle filter; the
Q-values are the arms' learnt ones through eq. 3 (``qmdp.option_values``)
with the arm's ``SuccessModel``. For a particle g taken as the truth:

- acting on the truth aims at g itself, so the gated option succeeds with
  p_true = P(success | aim offset 0) (1 without reach error), and the arm's
  best value is max_o V(o; p_true);
- acting on the estimate is the arm's own choice: it aims at the belief's
  mean m and picks o_E = argmax_o V(o; p_hat), p_hat the belief's mass of
  success (eq. 3's p_location); with g the truth, o_E succeeds with
  p_g = P(success | offset g - m), worth V(o_E; p_g).

    loss = sum_g w_g [max_o V(o; p_true) - V(o_E; p_g)] / sum_g w_g  >= 0,

zero when every particle is on the mean (the estimate is the truth), the
particles being the samples of the expectation. Plain numpy.
"""

from __future__ import annotations

import functools

import numpy as np

from gazedrake.arm_model.qmdp import SuccessModel, option_values
from gazedrake.task_model import ArmPosition, ArmState, HandStatus, TableStatus

GRASP_STATE = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
"""Where an arm acts on an object goal: the grasp decision."""

RELEASE_STATE = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
"""Where an arm acts on its container: the release decision."""


def acting_state(kind: str) -> ArmState:
    """The Table I state in which an arm acts on a goal of ``kind``."""
    return RELEASE_STATE if kind == "container" else GRASP_STATE


def module_loss(q: np.ndarray, state: ArmState, particles: np.ndarray, weights: np.ndarray,
                kind: str, success: SuccessModel) -> float:
    """Expected loss from uncertainty of one module (module docstring):
    particles (P, 2) and weights (P,) of the goal's belief, ``kind``
    "object" or "container"."""
    particles = np.asarray(particles, dtype=float)
    weights = np.asarray(weights, dtype=float)
    total = weights.sum()
    if total <= 0:
        raise ValueError("the belief needs a positive total weight")
    aim = weights @ particles / total
    p_each = success.probability(particles - aim, kind)
    p_hat = float(np.clip(weights @ p_each / total, 0.0, 1.0))
    # eq. 3 is elementwise in p: one table holds p_hat's, p_true's and every particle's values
    values = option_values(q, state, np.concatenate([[p_hat, success_on_target(success, kind)],
                                                     np.clip(p_each, 0.0, 1.0)]))
    chosen = int(np.argmax(values[0]))
    best_true = float(values[1].max())
    return float(weights @ (best_true - values[2:, chosen]) / total)


@functools.lru_cache(maxsize=16)
def success_on_target(success: SuccessModel, kind: str) -> float:
    """p_true: the success probability of an option aimed at the entity itself (offset 0)."""
    return float(success.probability(np.zeros((1, 2)), kind)[0])
