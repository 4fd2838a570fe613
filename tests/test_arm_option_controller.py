"""ArmOptionController as a device under test, commanded by its
ArmOptionChooser: options run to their end time, report their outcome
and re-target when the belief moves."""

import numpy as np
import pytest
from conftest import LoggedSystem, deterministic_scenario
from pydrake.systems.framework import DiagramBuilder

from gazedrake.control.arm_option_controller import MOVING, ArmOptionController
from gazedrake.control.option_chooser import ArmOptionChooser
from gazedrake.immutable import frozen_array
from gazedrake.messages import WorldState
from gazedrake.perception.memory.beliefs import BeliefSet, exact_belief
from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.task_model import ArmPosition, HandStatus, ObjectStatus, Option
from gazedrake.world.scene import AddScene, MakeHumanoidPlant

OBJECT_ID = 5


class GoToObjectPolicy:
    """moveToObject to entity 5 once, then nothing."""

    def choose(self, side, arm, beliefs, palm):
        if arm.option_count == 0 and beliefs.get(OBJECT_ID) is not None:
            return Option.MOVE_TO_OBJECT, OBJECT_ID
        return None

    @staticmethod
    def choice_record(side, option, beliefs, palm):
        return {}


OBJECT_SLOT = OBJECT_ID - 2
"""The pool slot of entity 5 (the containers are entities 0 and 1)."""


def _world(xy) -> WorldState:
    """A pool of 8 with entity 5 on the table at ``xy``."""
    status = np.zeros(8, int)
    status[OBJECT_SLOT] = ObjectStatus.ON_TABLE
    positions = np.zeros((8, 3))
    positions[OBJECT_SLOT] = [*xy, 0.02]
    return WorldState(status=frozen_array(status, int),
                      positions=frozen_array(positions))


def _beliefs(xy, version):
    return BeliefSet((exact_belief(OBJECT_ID, "object", [*xy, 0.02], 0.0),),
                     version)


@pytest.fixture
def harness():
    return _harness(GoToObjectPolicy())


def _harness(policy):
    """The right arm commanded by its chooser with ``policy``, entity 5 on
    the table and believed where it is. The last item fixes the
    beliefs."""
    scenario = deterministic_scenario()
    scene = AddScene(DiagramBuilder(), scenario)
    arm = ArmOptionController(
        side="right", scenario=scenario, scene=scene,
        ik_solver=ArmInverseKinematics(plant=MakeHumanoidPlant(), side="right"))
    chooser = ArmOptionChooser(side="right", policy=policy,
                               mean_durations=scenario.arms.option_mean_durations)
    logged = LoggedSystem(arm, partners=[chooser], connections=[
        (arm.GetOutputPort(name), chooser.GetInputPort(name))
        for name in ("controller_state", "palm_position")] + [
        (chooser.GetOutputPort("option_command"),
         arm.GetInputPort("option_command"))])
    context = logged.context
    chooser_context = chooser.GetMyMutableContextFromRoot(logged.root_context)

    def fix_beliefs(beliefs):
        chooser.GetInputPort("beliefs").FixValue(chooser_context, beliefs)

    arm.GetInputPort("world_state").FixValue(context,
                                             _world([0.25, -0.10]))
    fix_beliefs(_beliefs([0.25, -0.10], 1))
    clock = logged.start()
    return arm, context, clock, logged.log, fix_beliefs


def test_move_ends_on_time_with_its_outcome(harness):
    arm, context, clock, log, fix_beliefs = harness
    clock.AdvanceTo(0.05)
    state = arm.controller_state(context)
    assert state.phase == MOVING and state.option == Option.MOVE_TO_OBJECT
    clock.AdvanceTo(state.t_end + 0.02)
    end = log.of_kind("option_end")[0]
    assert end["time"] == pytest.approx(state.t_end, abs=1e-9)  # log rounding
    after = arm.controller_state(context)
    # The belief is the truth here: the move succeeds iff the controller's
    # own reach error stays within the sensitivity.
    on_object = after.reached and np.linalg.norm(after.reach_error[:2]) <= 0.01
    assert end["success"] == on_object
    expected = ArmPosition.ON_OBJECT if on_object else ArmPosition.ON_TABLE
    assert after.arm_position == expected
    assert after.hand_status == HandStatus.EMPTY
    palm = arm.GetOutputPort("palm_position").Eval(context)
    goal = [0.25, -0.15, 0.02 + 0.06]
    assert np.linalg.norm(palm - goal - after.reach_error) < 0.005


def test_a_wrong_belief_means_a_failed_reach(harness):
    """The hand goes where the belief says; the truth, 2 cm away, decides."""
    arm, context, clock, log, fix_beliefs = harness
    arm.GetInputPort("world_state").FixValue(context, _world([0.25, -0.08]))
    clock.AdvanceTo(0.05)
    clock.AdvanceTo(arm.controller_state(context).t_end + 0.02)
    end = log.of_kind("option_end")[0]
    assert not end["success"]
    assert arm.controller_state(context).arm_position == ArmPosition.ON_TABLE


def test_a_failed_reach_tells_the_memory_where_the_target_is_not(harness):
    """The arm reached its goal and felt nothing there: its status names the target and the
    disc, of the grasp sensitivity about where the grasp would have closed, that the truth lies
    outside of; the move's hand error (~1 cm) and the 2 cm offset put the truth beyond it."""
    arm, context, clock, log, fix_beliefs = harness
    arm.GetInputPort("world_state").FixValue(context, _world([0.25, -0.08]))
    assert arm.GetOutputPort("status").Eval(context).last_miss.count == 0
    clock.AdvanceTo(0.05)
    clock.AdvanceTo(arm.controller_state(context).t_end + 0.02)
    miss = arm.GetOutputPort("status").Eval(context).last_miss
    assert (miss.count, miss.target_id, miss.half_width, miss.square) == (1, OBJECT_ID, 0.01, False)
    reach_error = arm.controller_state(context).reach_error[:2]
    np.testing.assert_allclose(miss.centre, np.array([0.25, -0.10]) + reach_error, atol=0.005)
    assert np.linalg.norm(miss.centre - [0.25, -0.08]) > 0.01


def test_a_moved_belief_retargets_the_move(harness):
    arm, context, clock, log, fix_beliefs = harness
    clock.AdvanceTo(1.0)
    fix_beliefs(_beliefs([0.27, -0.06], 2))
    clock.AdvanceTo(1.05)
    assert log.count("retarget") == 1
    state = arm.controller_state(context)
    clock.AdvanceTo(state.t_end + 0.02)
    palm = arm.GetOutputPort("palm_position").Eval(context)
    goal = np.array([0.27, -0.11, 0.08]) + state.reach_error
    assert np.linalg.norm(palm - goal) < 0.005


def test_a_tiny_belief_change_does_not_replan(harness):
    arm, context, clock, log, fix_beliefs = harness
    clock.AdvanceTo(1.0)
    fix_beliefs(_beliefs([0.2505, -0.10], 2))
    clock.AdvanceTo(1.05)
    assert log.count("retarget") == 0


def test_the_palm_at_the_goal_follows_the_goal(harness):
    """The palm the outlook is given is the forward kinematics of the
    current ``q_goal``, also after a re-target replaced it."""
    arm, context, clock, _, fix_beliefs = harness
    clock.AdvanceTo(1.0)
    before = arm.controller_state(context)
    palm = arm._palm_at_goal(before)
    np.testing.assert_array_equal(palm, arm.palm_position(before.q_goal))
    assert not palm.flags.writeable
    fix_beliefs(_beliefs([0.27, -0.06], 2))
    clock.AdvanceTo(1.05)
    after = arm.controller_state(context)
    assert not np.array_equal(after.q_goal, before.q_goal)
    np.testing.assert_array_equal(arm._palm_at_goal(after),
                                  arm.palm_position(after.q_goal))


def test_joint_path_is_continuous(harness):
    arm, context, clock, _, fix_beliefs = harness
    previous = arm.GetOutputPort("q").Eval(context).copy()
    for t in np.arange(0.01, 3.5, 0.01):
        clock.AdvanceTo(t)
        q = arm.GetOutputPort("q").Eval(context)
        assert np.max(np.abs(q - previous)) < 0.05
        previous = q.copy()


class GraspObjectPolicy:
    """graspObject on entity 5 once, then nothing."""

    def choose(self, side, arm, beliefs, palm):
        if arm.option_count == 0:
            return Option.GRASP_OBJECT, OBJECT_ID
        return None

    @staticmethod
    def choice_record(side, option, beliefs, palm):
        return {}

    def success_probability(self, side, arm, beliefs):
        return None


def test_the_arm_reports_the_object_the_magnet_took():
    """The magnet takes the object nearest the palm: on a crowded table a
    neighbour of the target. The arm must report the object it really
    holds (the memory follows it), not the one it aimed at."""
    arm, context, clock, log, _ = _harness(GraspObjectPolicy())
    neighbour_slot = OBJECT_SLOT + 1
    world = _world([0.25, -0.10])
    status, positions = world.status.copy(), world.positions.copy()
    status[neighbour_slot] = ObjectStatus.IN_HAND
    positions[neighbour_slot] = [0.25, -0.09, 0.02]
    arm.GetInputPort("world_state").FixValue(context, world.replace(
        status=frozen_array(status, int), positions=frozen_array(positions),
        holding=frozen_array([neighbour_slot, -1], int),
        grip_seen=frozen_array([1, 0], int)))
    clock.AdvanceTo(0.05)
    clock.AdvanceTo(arm.controller_state(context).t_end + 0.02)
    end = log.of_kind("option_end")[0]
    assert end["option"] == "graspObject" and end["success"]
    held = arm.GetOutputPort("status").Eval(context)
    assert held.hand_status == HandStatus.GRASPING
    assert held.held_id == neighbour_slot + 2
