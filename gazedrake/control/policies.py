"""Option policies: which option an arm runs next.

A policy is called when an arm's option ends (and while the arm is idle) with
the arm's controller state, the current beliefs and the palm position; it
returns ``(Option, target_id)`` or ``None`` to wait. ``outlook`` says which
decision the arm faces next (``arm_outlook``), for the gaze strategies. The
rules that read tableStatus and the gating entity from the memory live here
only. ``ScriptedPolicy`` is the fixed pick-and-place sequence and serves
with the oracle (ground-truth) beliefs; the Q-MDP policy chooses over
particle beliefs.
"""

import dataclasses as dc

import numpy as np

from gazedrake.arm_model import goal_values
from gazedrake.arm_model.qmdp import ArmModel, location_probability, option_values
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.task_model import (
    OPTION_MEAN_DURATIONS,
    SIDE_Y_DIRECTION,
    ArmPosition,
    ArmState,
    HandStatus,
    Option,
    TableStatus,
)


@dc.dataclass(frozen=True)
class ValueGoals:
    """Goal choice by value (``arm_model.goal_values``): the object of
    largest expected discounted return under its belief, with the arms'
    ``model`` (learnt Q, discount, success model), the moveToObject
    duration ``move_duration`` (s, Table II's mean: the same for every
    goal, as the arm controller times it) and the SMDP's ``step_reward``."""

    model: ArmModel
    move_duration: float
    step_reward: float = -1.0

    def values(self, objects: list) -> np.ndarray:
        """V(g) of each belief of ``objects``."""
        p = np.array([location_probability(e, self.model.success) for e in objects])
        return goal_values.goal_values(self.model.q, p, np.full(len(objects), self.move_duration),
                                       self.model.discount, self.step_reward)

    def choose(self, objects: list, palm):
        """The goal of largest value, ties to the one nearest ``palm``."""
        distances = [np.linalg.norm(e.mean - palm[:2]) for e in objects]
        return objects[goal_values.best_goal(self.values(objects), distances)]


class SideAssignment:
    """Which entities belong to which arm: containers by their side,
    objects by the side of the table centre line their estimate lies on;
    and which of its side's objects an arm moves to next (``goal``): the
    nearest (the paper's task) or, with ``value_goals``, the one of largest
    value. The arms' policies and the outlook they publish for the gaze
    all ask ``goal``, so the gaze predicts the goal the arm will take."""

    def __init__(self, *, table_centre_y: float, container_ids: dict,
                 value_goals: ValueGoals | None = None):
        self._centre_y = table_centre_y
        self._containers = container_ids
        self._value_goals = value_goals

    def container(self, beliefs: BeliefSet, side):
        return beliefs.get(self._containers[side])

    def nearest_object(self, beliefs: BeliefSet, side, palm):
        """The object on ``side`` whose estimate is nearest the palm, or
        None."""
        return min(self.objects(beliefs, side), default=None,
                   key=lambda e: np.linalg.norm(e.mean - palm[:2]))

    @property
    def keeps_target(self) -> bool:
        """Whether a new moveToObject keeps the arm's current target while
        it is still believed on the side (the nearest-object rule) rather
        than choosing among all goals again (by value: every moveToObject
        is a choice of goal)."""
        return self._value_goals is None

    def on_side(self, beliefs: BeliefSet, side, entity_id: int):
        """The belief of object ``entity_id`` if it is believed on
        ``side`` (and not held), else None."""
        return next((o for o in self.objects(beliefs, side) if o.entity_id == entity_id), None)

    def next_target(self, beliefs: BeliefSet, side, target_id: int, palm):
        """The object a new moveToObject aims at: the current target when
        kept (``keeps_target``) and still on the side, else ``goal``; None
        when none is known."""
        current = self.on_side(beliefs, side, target_id) if self.keeps_target else None
        return self.goal(beliefs, side, palm) if current is None else current

    def goal_record(self, option, beliefs: BeliefSet, side, palm) -> dict:
        """For the log of a moveToObject under goal choice by value, the
        goal the nearest-object rule would have taken (``nearest_goal``),
        so a study can count how often value changes the goal; nothing
        otherwise (the default log is unchanged)."""
        if self._value_goals is None or option != Option.MOVE_TO_OBJECT:
            return {}
        nearest = self.nearest_object(beliefs, side, palm)
        return {} if nearest is None else {"nearest_goal": nearest.entity_id}

    def goal(self, beliefs: BeliefSet, side, palm):
        """The object on ``side`` the arm moves to next from ``palm``, or
        None: the nearest, or the one of largest value (``ValueGoals``)."""
        if self._value_goals is None:
            return self.nearest_object(beliefs, side, palm)
        objects = self.objects(beliefs, side)
        return self._value_goals.choose(objects, palm) if objects else None

    def objects(self, beliefs: BeliefSet, side) -> list:
        sign = SIDE_Y_DIRECTION[side]
        return [e for e in beliefs.of_kind("object") if not e.held
                and sign * (e.mean[1] - self._centre_y) > 0]


class ScriptedPolicy:
    """moveToObject, graspObject, moveToContainer, releaseObject, again,
    always to the arm's next goal on its side (``SideAssignment.goal``:
    the nearest object by default); waits at the table's
    rest point when there is nothing to pick."""

    def __init__(self, *, sides: SideAssignment):
        self._sides = sides

    def choose(self, side, arm, beliefs: BeliefSet, palm):
        if arm.hand_status == HandStatus.GRASPING:
            return self._carry(side, arm, beliefs)
        if arm.arm_position == ArmPosition.ON_OBJECT and beliefs.get(
                arm.target_id) is not None:
            return Option.GRASP_OBJECT, arm.target_id
        goal = self._sides.goal(beliefs, side, palm)
        if goal is not None:
            return Option.MOVE_TO_OBJECT, goal.entity_id
        if arm.arm_position != ArmPosition.ON_TABLE:
            return Option.MOVE_TO_TABLE, -1
        return None

    def outlook(self, side, arm, beliefs, palm=None,
                durations=OPTION_MEAN_DURATIONS) -> ArmOutlook:
        return arm_outlook(side, arm, beliefs, self._sides, palm, durations)

    @staticmethod
    def success_probability(side, arm, beliefs):
        """The scripted sequence predicts nothing."""
        return None

    def choice_record(self, side, option, beliefs, palm) -> dict:
        """What the log keeps of the choice (``SideAssignment.goal_record``)."""
        return self._sides.goal_record(option, beliefs, side, palm)

    def _carry(self, side, arm, beliefs):
        container = self._sides.container(beliefs, side)
        if arm.arm_position == ArmPosition.ON_CONTAINER:
            return Option.RELEASE_OBJECT, arm.target_id
        if container is None:
            return None
        return Option.MOVE_TO_CONTAINER, container.entity_id


def table_status(sides: SideAssignment, beliefs: BeliefSet, side,
                 hand_status: HandStatus) -> TableStatus:
    """tableStatus as the arm reads it from the memory: objects on the
    table when the memory holds an object on the arm's side, or while the
    hand holds one (that object is still to be placed)."""
    if hand_status == HandStatus.GRASPING or sides.objects(beliefs, side):
        return TableStatus.OBJECTS_ON_TABLE
    return TableStatus.EMPTY


def arm_outlook(side, arm, beliefs: BeliefSet, sides: SideAssignment,
                palm=None, durations=OPTION_MEAN_DURATIONS) -> ArmOutlook:
    """The decision the arm faces next (``messages.ArmOutlook``): the state
    its option under way ends in, with tableStatus and the gating entity as
    the policy will see them; it needs a search when it knows no object on
    its side or, holding one, has never seen its container. With ``palm``
    (where the option under way leaves the palm) the outlook also holds
    the gated decision after it (``following_decision``), timed with the
    mean option ``durations``."""
    state = arm.next_decision_state()
    grasping = state.hand_status == HandStatus.GRASPING
    known = (sides.container(beliefs, side) is not None if grasping
             else bool(sides.objects(beliefs, side)))
    state = dc.replace(state, table_status=table_status(
        sides, beliefs, side, state.hand_status))
    gate = gating_entity(state, arm.target_id, sides, beliefs, side)
    horizon = {}
    if palm is not None:
        then_state, then_entity, delay = following_decision(
            state, arm.target_id, sides, beliefs, side, palm, durations)
        horizon = {"then_state": then_state, "then_entity_id": then_entity,
                   "then_at": float(arm.t_end + delay) if then_entity >= 0
                   else float("inf")}
    return ArmOutlook(side, state, gate, needs_search=not known,
                      target_id=arm.target_id, decision_at=arm.t_end,
                      **horizon)


def following_decision(state: ArmState, target_id: int,
                       sides: SideAssignment, beliefs: BeliefSet, side,
                       palm, durations) -> tuple:
    """(state, gating entity, delay) of the next decision gated by a
    location after the one in ``state``, on the path where every option
    succeeds (the task's cycle): with an object in the hand or about to be
    grasped, the release over the container (graspObject if still to do,
    then moveToContainer); otherwise the grasp of the next object, which
    the arm's own rule picks from the memory as it is
    (``SideAssignment.next_target`` from the palm: over the container
    after a release). The delay sums the options' mean
    ``durations``; the entity is -1 when the memory holds none."""
    d = np.asarray(durations, dtype=float)
    about_to_grasp = (state.arm_position == ArmPosition.ON_OBJECT
                      and state.hand_status == HandStatus.EMPTY)
    if about_to_grasp or state.hand_status == HandStatus.GRASPING:
        if state.arm_position == ArmPosition.ON_CONTAINER:
            return _next_grasp(sides, beliefs, side, -1, d[Option.RELEASE_OBJECT],
                               d, _container_xy(sides, beliefs, side, palm))
        delay = d[Option.MOVE_TO_CONTAINER] + (d[Option.GRASP_OBJECT] if about_to_grasp else 0.0)
        release = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
        container = sides.container(beliefs, side)
        return release, (-1 if container is None else container.entity_id), delay
    return _next_grasp(sides, beliefs, side, target_id, 0.0, d, np.asarray(palm, dtype=float)[:2])


def _container_xy(sides, beliefs, side, palm) -> np.ndarray:
    container = sides.container(beliefs, side)
    return np.asarray(palm, dtype=float)[:2] if container is None else container.mean


def _next_grasp(sides, beliefs, side, target_id, delay, durations, from_xy) -> tuple:
    """The grasp decision on the object the arm would move to next."""
    grasp = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
    goal = sides.next_target(beliefs, side, target_id, from_xy)
    entity = -1 if goal is None else goal.entity_id
    return grasp, entity, delay + durations[Option.MOVE_TO_OBJECT]


def gating_entity(state: ArmState, target_id: int, sides: SideAssignment,
                  beliefs: BeliefSet, side) -> int:
    """The entity whose location decides the arm's next option (eq. 3):
    the object under the hand before a grasp, the container under it
    before a release; -1 when no option of ``state`` depends on one."""
    if state.hand_status == HandStatus.GRASPING:
        container = sides.container(beliefs, side)
        if state.arm_position == ArmPosition.ON_CONTAINER and container:
            return container.entity_id
        return -1
    if state.arm_position == ArmPosition.ON_OBJECT and beliefs.get(
            target_id) is not None:
        return target_id
    return -1


class QmdpPolicy:
    """The paper's option choice (eqs. 2-3): the Q-MDP option for the arm's
    Table I state over the particle belief of the entity that gates it.

    tableStatus is "objects on table" when the memory holds an object on
    the arm's side; the target object is ``SideAssignment.next_target``:
    the current one while it is still believed on the side, else the
    nearest (by default), or the goal of largest value.
    Options need a known target
    (moveToObject an object, moveToContainer the container): without one
    the arm goes to the rest point and waits there.
    """

    def __init__(self, *, model: ArmModel, sides: SideAssignment):
        self._q = np.asarray(model.q)
        self._sides = sides
        self._success = model.success

    def success_probability(self, side, arm, beliefs) -> float:
        """p_location of the entity that gates the arm's next option (1
        when none does): what the arm predicts for its grasp or release."""
        state = self.arm_state(side, arm, beliefs)
        gate = gating_entity(state, arm.target_id, self._sides, beliefs,
                             side)
        return 1.0 if gate < 0 else location_probability(
            beliefs.get(gate), self._success.for_side(side))

    def choice_record(self, side, option, beliefs, palm) -> dict:
        """What the log keeps of the choice (``SideAssignment.goal_record``)."""
        return self._sides.goal_record(option, beliefs, side, palm)

    def arm_state(self, side, arm, beliefs) -> ArmState:
        return arm.arm_state(table_status(self._sides, beliefs, side,
                                          arm.hand_status))

    def outlook(self, side, arm, beliefs, palm=None,
                durations=OPTION_MEAN_DURATIONS) -> ArmOutlook:
        return arm_outlook(side, arm, beliefs, self._sides, palm, durations)

    def choose(self, side, arm, beliefs: BeliefSet, palm):
        state = self.arm_state(side, arm, beliefs)
        gate = gating_entity(state, arm.target_id, self._sides, beliefs,
                             side)
        p = 1.0 if gate < 0 else location_probability(
            beliefs.get(gate), self._success.for_side(side))
        option = Option(int(np.argmax(option_values(self._q, state, p))))
        target = self._target(option, side, arm, beliefs, palm)
        if target is None:
            return self._rest(arm)
        return option, target

    def _target(self, option, side, arm, beliefs, palm):
        if option == Option.MOVE_TO_TABLE:
            return -1
        if option in (Option.MOVE_TO_CONTAINER, Option.RELEASE_OBJECT):
            container = self._sides.container(beliefs, side)
            return None if container is None else container.entity_id
        under_hand = self._sides.on_side(beliefs, side, arm.target_id)
        if option == Option.GRASP_OBJECT and under_hand is not None:
            return under_hand.entity_id
        goal = self._sides.next_target(beliefs, side, arm.target_id, palm)
        return None if goal is None else goal.entity_id

    @staticmethod
    def _rest(arm):
        if arm.arm_position != ArmPosition.ON_TABLE:
            return Option.MOVE_TO_TABLE, -1
        return None


class RestingPolicy:
    """The arm at rest of the single-arm task (``task.working_arms``): it
    never starts an option, so it stays where the trial starts it, beside
    the table; its outlook says it is not at work, so the gaze strategies
    serve it nothing."""

    @staticmethod
    def choose(side, arm, beliefs, palm):
        return None

    @staticmethod
    def outlook(side, arm, beliefs, palm=None, durations=OPTION_MEAN_DURATIONS) -> ArmOutlook:
        return ArmOutlook(side, arm.arm_state(TableStatus.EMPTY), working=False,
                          decision_at=float("inf"))

    @staticmethod
    def success_probability(side, arm, beliefs):
        """A resting arm predicts nothing."""
        return None

    @staticmethod
    def choice_record(side, option, beliefs, palm) -> dict:
        """A resting arm chooses nothing."""
        return {}
