"""``PolicyStrategy``: a gaze policy written for the Gymnasium environment
(``rl.environment``), run as an ordinary gaze strategy.

A policy is a callable ``policy(observation, action_mask) -> action`` on
the environment's own observation and mask (``gaze_observation``), so a
policy learnt through the environment (its weights evaluated with numpy,
say) runs in every trial, study and script once a ``StrategyEntry`` names
this class with the policy among its ``parameters``. The strategy keeps
the entity slots of its trial as the environment keeps those of its
episode: posed the same decisions, it poses the policy the same
observations, and an action it answers fixates the same candidate.
"""

from collections.abc import Callable

import numpy as np

from gazedrake.decision.gaze_observation import DEFAULT_OBJECT_SLOTS, EntitySlots, SpaceLayout
from gazedrake.decision.gaze_strategies import GazeChoice, GazeProblem, candidate_choice

GazePolicy = Callable[[dict, np.ndarray], int]
"""(observation, action mask) -> action, as the environment poses them."""


class PolicyStrategy:
    """Fixates what ``policy`` answers to each decision's observation. The
    observation's clock counts down from ``duration`` (the episodes the
    policy was made for; a longer trial's times are clipped to it), its
    entity slots are ``object_slots`` (the environment's); the search
    points are the problem's own. A masked action is refused
    (``ValueError``), as the environment refuses it. A policy's answer
    takes no time to weigh, so it does not deliberate ("paper" charges it
    nothing)."""

    deliberates = False

    def __init__(self, *, policy: GazePolicy, duration: float = 300.0, object_slots: int = DEFAULT_OBJECT_SLOTS,
                 name: str = "policy"):
        self._policy = policy
        self._duration = float(duration)
        self._object_slots = int(object_slots)
        self._name = name
        self._layout: SpaceLayout | None = None
        self._slots: EntitySlots | None = None

    def decide(self, problem: GazeProblem) -> GazeChoice:
        layout = self._layout_of(problem)
        slot_of = self._slots.update(problem.entity_ids)
        mask = layout.action_mask(slot_of)
        action = layout.checked_action(self._act(layout.observe(problem, slot_of), mask.copy(), problem), mask)
        candidate = layout.candidate_of_action(action, problem, slot_of)
        return candidate_choice(problem, candidate, {"strategy": self._name, "action": action})

    def _act(self, observation: dict, mask: np.ndarray, problem: GazeProblem) -> int:
        """The policy's action for one decision's observation and mask."""
        return self._policy(observation, mask)

    def _layout_of(self, problem: GazeProblem) -> SpaceLayout:
        """The trial's layout, made at its first decision (when the number
        of search points is known)."""
        if self._layout is None:
            self._layout = SpaceLayout(self._object_slots, problem.search_points.shape[0], self._duration)
            self._slots = EntitySlots(self._layout)
        return self._layout
