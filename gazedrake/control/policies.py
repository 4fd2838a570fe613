"""Option policies: which option an arm runs next.

A policy is called when an arm's option ends (and while the arm is idle) with
the arm's controller state, the current beliefs and the palm position; it
returns ``(Option, target_id)`` or ``None`` to wait. ``ScriptedPolicy`` is the
fixed pick-and-place sequence and serves with the oracle (ground-truth)
beliefs; the Q-MDP policy chooses over particle beliefs.
"""

import numpy as np

from gazedrake.decision.smdp import ArmPosition, HandStatus, Option
from gazedrake.perception.beliefs import BeliefSet


class SideAssignment:
    """Which entities belong to which arm: containers by their side,
    objects by the side of the table centre line their estimate lies on."""

    def __init__(self, *, table_centre_y: float, container_ids: dict):
        self._centre_y = table_centre_y
        self._containers = container_ids

    def container(self, beliefs: BeliefSet, side):
        return beliefs.get(self._containers[side])

    def objects(self, beliefs: BeliefSet, side) -> list:
        sign = 1.0 if side == "left" else -1.0
        return [e for e in beliefs.of_kind("object") if not e.held
                and sign * (e.mean[1] - self._centre_y) > 0]


class ScriptedPolicy:
    """moveToObject, graspObject, moveToContainer, releaseObject, again,
    always to the nearest object on the arm's side; waits at the table's
    rest point when there is nothing to pick."""

    def __init__(self, *, sides: SideAssignment):
        self._sides = sides

    def choose(self, side, arm, beliefs: BeliefSet, palm):
        if arm.hand_status == HandStatus.GRASPING:
            return self._carry(side, arm, beliefs)
        if arm.arm_position == ArmPosition.ON_OBJECT and beliefs.get(
                arm.target_id) is not None:
            return Option.GRASP_OBJECT, arm.target_id
        objects = self._sides.objects(beliefs, side)
        if objects:
            nearest = min(objects, key=lambda e: np.linalg.norm(
                e.mean - palm[:2]))
            return Option.MOVE_TO_OBJECT, nearest.entity_id
        if arm.arm_position != ArmPosition.ON_TABLE:
            return Option.MOVE_TO_TABLE, -1
        return None

    def _carry(self, side, arm, beliefs):
        container = self._sides.container(beliefs, side)
        if arm.arm_position == ArmPosition.ON_CONTAINER:
            return Option.RELEASE_OBJECT, arm.target_id
        if container is None:
            return None
        return Option.MOVE_TO_CONTAINER, container.entity_id
