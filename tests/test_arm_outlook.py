"""The arm's next-decision outlook: the state its option under way ends in,
tableStatus and the gating entity as its policy reads them, whether it
needs a search; and the arm's chooser publishes it on its ``outlook``
port."""

import dataclasses as dc

import pytest

from gazedrake.control.arm_option_controller import IDLE, MOVING, ArmControllerState, palm_position
from gazedrake.control.option_chooser import ArmOptionChooser
from gazedrake.control.policies import ScriptedPolicy, SideAssignment, arm_outlook
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.beliefs import BeliefSet, exact_belief
from gazedrake.task_model import OPTION_MEAN_DURATIONS, ArmPosition, HandStatus, Option, TableStatus

SIDES = SideAssignment(table_centre_y=0.0, container_ids={"right": 0, "left": 1})
RIGHT_OBJECT, LEFT_OBJECT, RIGHT_CONTAINER = 5, 6, 0


def _beliefs(*entities):
    known = {RIGHT_OBJECT: ("object", [0.27, -0.10, 0.02]),
             LEFT_OBJECT: ("object", [0.27, 0.10, 0.02]),
             RIGHT_CONTAINER: ("container", [0.24, -0.24, 0.015])}
    return BeliefSet(tuple(exact_belief(e, *known[e], 0.0) for e in sorted(entities)), 1)


def _arm(phase=IDLE, option=-1, target=-1, position=ArmPosition.ON_TABLE, hand=HandStatus.EMPTY):
    return ArmControllerState(phase=phase, option=int(option), target_id=target, arm_position=position,
                              hand_status=hand)


@pytest.mark.parametrize("arm, beliefs, expected", [
    # idle on its object: grasp or not, gated by that object
    (_arm(target=RIGHT_OBJECT, position=ArmPosition.ON_OBJECT), _beliefs(RIGHT_OBJECT),
     ((ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE), RIGHT_OBJECT, False)),
    # moving to its object: the decision at the object, gated by it
    (_arm(MOVING, Option.MOVE_TO_OBJECT, RIGHT_OBJECT), _beliefs(RIGHT_OBJECT),
     ((ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE), RIGHT_OBJECT, False)),
    # grasping, container known: the next decision holds the object (table still to clear),
    # nothing gates it
    (_arm(MOVING, Option.GRASP_OBJECT, RIGHT_OBJECT, ArmPosition.ON_OBJECT),
     _beliefs(RIGHT_OBJECT, RIGHT_CONTAINER),
     ((ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE), -1, False)),
    # carrying to a known container: the release is gated by the container
    (_arm(MOVING, Option.MOVE_TO_CONTAINER, RIGHT_CONTAINER, ArmPosition.ON_OBJECT, HandStatus.GRASPING),
     _beliefs(RIGHT_CONTAINER),
     ((ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE), RIGHT_CONTAINER, False)),
    # holding an object, container never seen: a search
    (_arm(position=ArmPosition.ON_OBJECT, hand=HandStatus.GRASPING), _beliefs(),
     ((ArmPosition.ON_OBJECT, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE), -1, True)),
    # nothing known on its side (the left object is the other arm's): a search, table empty
    (_arm(), _beliefs(LEFT_OBJECT),
     ((ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.EMPTY), -1, True)),
])
def test_outlook_of_the_next_decision(arm, beliefs, expected):
    outlook = arm_outlook("right", arm, beliefs, SIDES)
    state, gate, needs_search = expected
    assert (tuple(dc.astuple(outlook.state)), outlook.entity_id, outlook.needs_search) == (
        state, gate, needs_search)
    assert outlook.side == "right" and outlook.target_id == arm.target_id


def test_the_chooser_publishes_its_policy_outlook():
    policy = ScriptedPolicy(sides=SIDES)
    chooser = ArmOptionChooser(side="right", policy=policy, mean_durations=OPTION_MEAN_DURATIONS)
    context = chooser.CreateDefaultContext()
    state = ArmControllerState()
    chooser.GetInputPort("controller_state").FixValue(context, state)
    chooser.GetInputPort("palm_position").FixValue(context, palm_position("right", state.q_goal))
    beliefs = _beliefs(RIGHT_OBJECT)
    chooser.GetInputPort("beliefs").FixValue(context, beliefs)
    published = chooser.GetOutputPort("outlook").Eval(context)
    assert isinstance(published, ArmOutlook)
    assert published == policy.outlook("right", state, beliefs, palm=palm_position("right", state.q_goal),
                                       durations=OPTION_MEAN_DURATIONS)
    assert published.then_entity_id == RIGHT_OBJECT and published.then_at > published.decision_at
    command = chooser.GetOutputPort("option_command").Eval(context)
    assert (command.option, command.target_id, command.estimate_version) == (
        Option.MOVE_TO_OBJECT, RIGHT_OBJECT, beliefs.version)
    assert list(command.target_position) == [0.27, -0.10, 0.02]
