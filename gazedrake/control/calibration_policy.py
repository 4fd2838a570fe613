"""A calibration device, not a strategy: an arm that grasps whenever its
hand is over an object, whatever its belief's success probability.

The Q-MDP policy grasps only when its belief makes the grasp worth it, so
its grasps are predicted to succeed with 0.95 or more almost always and
the beliefs' low-confidence region goes untested. Wrapped in
``GraspWhateverPolicy`` (scenario ``policy.calibration_grasps: true``), an
arm that arrives over an object grasps it at once, so the logged
``predicted_success`` covers the low-confidence region too and
``benchmarks/calibration.py`` can test it. Everything else (where the arm
goes, what it predicts, its outlook) is the wrapped policy's.
"""

from gazedrake.task_model import ArmPosition, HandStatus, Option


class GraspWhateverPolicy:
    """``policy`` with one change: an empty hand over a believed object
    grasps it."""

    def __init__(self, policy):
        self._policy = policy

    def choose(self, side, arm, beliefs, palm):
        if (arm.hand_status == HandStatus.EMPTY
                and arm.arm_position == ArmPosition.ON_OBJECT
                and beliefs.get(arm.target_id) is not None):
            return Option.GRASP_OBJECT, arm.target_id
        return self._policy.choose(side, arm, beliefs, palm)

    def __getattr__(self, name):
        """Every other method (``success_probability``, ``outlook``, ...)
        is the wrapped policy's."""
        return getattr(self._policy, name)
