"""The arm's next-decision outlook: the state its option under way ends in,
tableStatus and the gating entity as its policy reads them, whether it
needs a search; and the controller's ``outlook`` port publishes it."""

import dataclasses as dc

import pytest
from conftest import deterministic_scenario
from pydrake.systems.framework import DiagramBuilder

from gazedrake.control.arm_option_controller import IDLE, MOVING, ArmControllerState, ArmOptionController
from gazedrake.control.policies import ScriptedPolicy, SideAssignment, arm_outlook
from gazedrake.diagram import _arm_settings
from gazedrake.messages import ArmOutlook, WorldState
from gazedrake.perception.beliefs import BeliefSet, exact_belief
from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.task_model import ArmPosition, HandStatus, Option, TableStatus
from gazedrake.world.scene import AddScene, MakeHumanoidPlant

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


def test_the_controller_publishes_its_policy_outlook():
    scenario = deterministic_scenario()
    scene = AddScene(DiagramBuilder(), scenario)
    policy = ScriptedPolicy(sides=SIDES)
    arm = ArmOptionController(
        side="right", settings=_arm_settings(scenario, scene),
        ik_solver=ArmInverseKinematics(plant=MakeHumanoidPlant(), side="right"), policy=policy)
    context = arm.CreateDefaultContext()
    arm.GetInputPort("world_state").FixValue(context, WorldState())
    beliefs = _beliefs(RIGHT_OBJECT)
    arm.GetInputPort("beliefs").FixValue(context, beliefs)
    published = arm.GetOutputPort("outlook").Eval(context)
    assert isinstance(published, ArmOutlook)
    state = arm.controller_state(context)
    assert published == policy.outlook("right", state, beliefs, palm=arm.palm_position(state.q_goal),
                                       durations=_arm_settings(scenario, scene).mean_durations)
    assert published.then_entity_id == RIGHT_OBJECT and published.then_at > published.decision_at
    status = arm.GetOutputPort("status").Eval(context)
    assert (status.arm_position, status.hand_status, status.held_id) == (
        ArmPosition.OUTSIDE_TABLE, HandStatus.EMPTY, -1)
