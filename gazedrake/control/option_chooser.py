"""ArmOptionChooser: the agent's side of an arm, which option it runs next.

A thin adapter around an option policy (``control.policies``): from the
arm's ``ArmControllerState`` (what the station's ``ArmOptionController``
reports of itself), its palm and the current beliefs it computes the
``messages.OptionCommand`` the arm runs and the ``messages.ArmOutlook``
the gaze strategies weigh. It holds no state: both are functions of its
inputs, so the arm asks at the instant it is idle and the answer is the
policy's of that instant.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.control.arm_option_controller import IDLE, WAITING, ArmControllerState, palm_position
from gazedrake.immutable import frozen_array
from gazedrake.messages import ArmOutlook, OptionCommand
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.task_model import Option


class ArmOptionChooser(LeafSystem):
    """Chooses one arm's options with its policy.

    .. pydrake_system::

        name: ArmOptionChooser
        input_ports:
        - controller_state
        - palm_position
        - beliefs
        output_ports:
        - option_command
        - outlook

    ``controller_state`` is the arm's ``ArmControllerState``,
    ``palm_position`` its palm (3,), ``beliefs`` a ``BeliefSet``.
    ``option_command``: for an idle arm the policy's next option, for a
    moving one the latest estimate of its target (``OptionCommand``).
    ``outlook``: the arm's next decision as its policy will face it.
    """

    def __init__(self, *, side, policy, mean_durations):
        """``mean_durations`` are Table II's mean option durations (s), by
        which the outlook times the decisions after the next."""
        super().__init__()
        self._side = side
        self._policy = policy
        self._durations = tuple(mean_durations)
        self._last_palm_at_goal = (None, None)
        self._arm = self.DeclareAbstractInputPort(
            "controller_state", Value(ArmControllerState()))
        self._palm = self.DeclareVectorInputPort("palm_position", 3)
        self._beliefs = self.DeclareAbstractInputPort(
            "beliefs", Value(BeliefSet()))
        self.DeclareAbstractOutputPort(
            "option_command", lambda: Value(OptionCommand()),
            self._CalcCommand,
            prerequisites_of_calc={self._arm.ticket(), self._palm.ticket(),
                                   self._beliefs.ticket()})
        self.DeclareAbstractOutputPort(
            "outlook", lambda: Value(ArmOutlook()), self._CalcOutlook,
            prerequisites_of_calc={self._arm.ticket(),
                                   self._beliefs.ticket()})

    def _palm_at_goal(self, arm) -> np.ndarray:
        """The palm where the option under way leaves it. The outlook asks
        at every change of the beliefs, the goal changes only when an
        option starts or re-targets: the last answer is kept, keyed by the
        (never-changed) ``q_goal`` array itself."""
        q_goal, palm = self._last_palm_at_goal
        if arm.q_goal is not q_goal:
            palm = frozen_array(palm_position(self._side, arm.q_goal))
            self._last_palm_at_goal = (arm.q_goal, palm)
        return palm

    def _CalcOutlook(self, context, output):
        arm = self._arm.Eval(context)
        output.set_value(self._policy.outlook(
            self._side, arm, self._beliefs.Eval(context),
            palm=self._palm_at_goal(arm), durations=self._durations))

    def _CalcCommand(self, context, output):
        arm = self._arm.Eval(context)
        beliefs = self._beliefs.Eval(context)
        if arm.phase != IDLE:
            output.set_value(_estimate(arm.target_id, beliefs))
        elif arm.option == WAITING and beliefs.version == arm.beliefs_version:
            output.set_value(OptionCommand(estimate_version=beliefs.version))
        else:
            output.set_value(self._choice(arm, beliefs,
                                          self._palm.Eval(context)))

    def _choice(self, arm, beliefs, palm) -> OptionCommand:
        """The policy's next option for the idle ``arm``, with what the log
        keeps of it."""
        choice = self._policy.choose(self._side, arm, beliefs, palm)
        if choice is None:
            return OptionCommand(estimate_version=beliefs.version)
        option, target_id = choice
        record = {**self._prediction(option, arm, beliefs),
                  **self._policy.choice_record(self._side, option, beliefs,
                                               palm)}
        command = _estimate(target_id, beliefs)
        return OptionCommand(int(option), command.target_id,
                             command.target_position,
                             command.estimate_version,
                             tuple(record.items()))

    def _prediction(self, option, arm, beliefs) -> dict:
        """The success the policy predicts for a grasp or release about to
        start (``predicted_success``), for the log; nothing otherwise."""
        if option not in (Option.GRASP_OBJECT, Option.RELEASE_OBJECT):
            return {}
        p = self._policy.success_probability(self._side, arm, beliefs)
        return {} if p is None else {"predicted_success": float(p)}


def _estimate(target_id, beliefs: BeliefSet) -> OptionCommand:
    """A command that carries only the latest estimate of ``target_id``."""
    target = beliefs.get(target_id) if target_id >= 0 else None
    position = None if target is None else frozen_array(target.position3)
    return OptionCommand(target_id=target_id, target_position=position,
                         estimate_version=beliefs.version)
