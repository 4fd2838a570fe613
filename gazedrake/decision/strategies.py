"""Gaze strategies: each answers "where next?" with a ``Decision``.

``ArmTargetsStrategy`` is the scripted one: it looks at each arm's current
target in turn.
"""

from gazedrake.decision.arbiter import Decision, DecisionInputs


class ArmTargetsStrategy:
    """Looks at the right arm's target, then the left's, and so on; an arm
    with no target gets a look at its side's search point instead."""

    def __init__(self, *, search_points):
        self._search_points = {side: tuple(point)
                               for side, point in search_points.items()}

    def decide(self, inputs: DecisionInputs) -> Decision:
        side = ("right", "left")[inputs.decision_count % 2]
        target_id = inputs.arms[side].target_id
        target = inputs.beliefs.get(target_id) if target_id >= 0 else None
        if target is None:
            return Decision(self._search_points[side], -1, {"arm": side})
        return Decision(tuple(target.position3), target_id, {"arm": side})
