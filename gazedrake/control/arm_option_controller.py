"""ArmOptionController: runs one arm's options of Table II as discrete events.

The station's side of an arm, what a real arm's controllers do: it runs
the option it is commanded (``messages.OptionCommand``, from the agent's
``ArmOptionChooser``) once it is idle. The option's palm goal comes from
the command's estimate of its target, Drake's InverseKinematics turns it
into arm angles (palm down), and the arm follows a joint-space min-jerk
path for a duration drawn around the Table II mean. While it moves, a
changed estimate of the target re-plans the rest of the path. The option
ends at its end time; graspObject and releaseObject end one handshake
later at the same instant, when the World has acted on the magnet (see
``gazedrake.event_clock``); the next option starts one round after the
end, when the chooser has seen the arm idle.

Where a move ends is decided by the truth, as in the paper ("armPosition is
onObject" iff the hand is within the threshold of the object): the hand goes
where the belief says, and the outcome (``option_execution.reach_outcome``)
compares the palm with the true object or container, so a wrong belief
means a failed move. The arm learns the outcome as the simulator's robot
did. Before a grasp or release the arm logs the success its policy
predicts (the command's ``record``), for the calibration benchmark.
"""

import dataclasses as dc

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem

from gazedrake.control import option_execution as execution
from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.immutable import Immutable, frozen_array
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import ArmStatus, MissedReach, OptionCommand, WorldState
from gazedrake.random_streams import stream_rng
from gazedrake.robot import icub_kinematics as ik
from gazedrake.robot.min_jerk import min_jerk
from gazedrake.task_model import (
    OPTION_NAMES,
    SIDES,
    ArmPosition,
    ArmState,
    HandStatus,
    ObjectStatus,
    Option,
    TableStatus,
)

IDLE, MOVING, AWAITING_WORLD = "idle", "moving", "awaiting_world"
WAITING = -2
"""``option`` of an idle arm whose policy chose to wait."""

HOME_POSTURE = np.deg2rad([-30.0, 60.0, 0.0, 70.0, 0.0, 0.0, 0.0])
"""Arm angles at the start of a trial: hand lifted beside the table
(outsideTable)."""


@dc.dataclass(frozen=True)
class ArmControllerState(Immutable):
    """One arm's controller at one moment. Replaced, never changed."""

    phase: str = IDLE
    option: int = -1
    target_id: int = -1
    t_start: float = 0.0
    t_end: float = 0.0
    q_start: np.ndarray = dc.field(
        default_factory=lambda: frozen_array(HOME_POSTURE))
    q_goal: np.ndarray = dc.field(
        default_factory=lambda: frozen_array(HOME_POSTURE))
    goal: np.ndarray = dc.field(default_factory=lambda: frozen_array([0.0] * 3))
    """The palm goal from the target's estimate, without the reach error."""

    reach_error: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([0.0] * 3))
    reached: bool = True
    """Whether IK found a posture for the move's goal."""

    grip: int = 0
    held_id: int = -1
    """The object in the hand, as the arm knows it (-1: none)."""

    arm_position: ArmPosition = ArmPosition.OUTSIDE_TABLE
    hand_status: HandStatus = HandStatus.EMPTY
    option_count: int = 0
    failure_count: int = 0
    last_miss: MissedReach = MissedReach()
    """The latest move that reached its goal off its target."""

    beliefs_version: int = -1
    """The ``OptionCommand.estimate_version`` last acted on."""

    def arm_state(self, table_status: TableStatus) -> ArmState:
        return ArmState(self.arm_position, self.hand_status, table_status)

    def next_decision_state(self) -> ArmState:
        """The Table I state (tableStatus aside) in which the arm makes its
        next decision: its current one when idle, else the one its option
        under way ends in when it succeeds."""
        state = self.arm_state(TableStatus.OBJECTS_ON_TABLE)
        if self.phase == IDLE or self.option < 0:
            return state
        option = Option(self.option)
        if option == Option.GRASP_OBJECT:
            return execution.state_after_grasp(state, held=True)
        if option == Option.RELEASE_OBJECT:
            return execution.state_after_release(state)
        return execution.state_after_move(option, state, success=True)

    def status(self) -> ArmStatus:
        return ArmStatus(self.arm_position, self.hand_status, self.held_id, self.last_miss)

    def q_at(self, time: float) -> np.ndarray:
        return min_jerk(self.q_start, self.q_goal, time - self.t_start,
                        max(self.t_end - self.t_start, 1e-9))


def option_geometry(scenario, table_height: float) -> execution.OptionGeometry:
    """Where the options of ``scenario`` leave the right palm (the left's
    mirrored), on a table top at ``table_height``."""
    arms = scenario.arms
    return execution.OptionGeometry(
        table_height=table_height, hover_offset_right=tuple(arms.hover_offset),
        grasp_height=arms.grasp_height, release_height=arms.release_height,
        rest_xy_right=tuple(scenario.workspace.rest_xy),
        release_offset_right=tuple(arms.release_offset))


def palm_position(side, q_arm) -> np.ndarray:
    """Palm centre in the world frame at arm angles ``q_arm`` (iKin forward
    kinematics)."""
    pose = ik.X_WORLD_ROOT @ ik.palm_pose_root(side, q_arm)
    return pose[:3, 3]


class ArmOptionController(LeafSystem):
    """Runs one arm's commanded options and publishes its joint angles.

    .. pydrake_system::

        name: ArmOptionController
        input_ports:
        - option_command
        - world_state
        output_ports:
        - q
        - palm_position
        - grip
        - status
        - controller_state
        - log_records
        - next_update_time

    ``option_command`` is the ``messages.OptionCommand`` of the arm's
    policy; ``world_state`` the World's ``WorldState`` (read for the
    magnet handshake and for the outcome of a move, the truth). ``q``
    holds the 7 arm angles. ``status`` is the ``messages.ArmStatus`` (the
    hand, for the memory), ``controller_state`` the whole
    ``ArmControllerState`` (the option under way and the arm's Table I
    state, for its policy), ``log_records`` the option starts,
    re-targets and ends of the latest update that made any
    (``gazedrake.log_records``), ``next_update_time`` the end of the
    option under way.
    """

    def __init__(self, *, side, scenario, scene, ik_solver):
        """``scenario`` gives the options' durations, reach error,
        re-target distance and geometry (its ``arms`` section), the grasp
        sensitivity and the seed; ``scene`` (a ``SceneLayout``) where the
        containers are and which pool slot holds each object, to read the
        truth; ``ik_solver`` an ``ArmInverseKinematics`` of this arm."""
        super().__init__()
        self._side = side
        self._arm = SIDES.index(side)
        self._config = scenario.arms
        self._seed = scenario.random_seed
        self._sensitivity = scenario.task.grasp_sensitivity
        self._geometry = option_geometry(scenario, scene.table_height)
        self._object_slots = {e.entity_id: slot
                              for slot, e in enumerate(scene.objects)}
        """Object entity id -> the World's pool slot (to read the truth)."""
        self._container_xy = {e.entity_id: scene.container_positions[e.side][:2]
                              for e in scene.containers.values()}
        """Container entity id -> its true centre (x, y)."""
        self._ik = ik_solver
        self._last_palm_at_goal = (None, None)
        self._command = self.DeclareAbstractInputPort(
            "option_command", Value(OptionCommand()))
        self._world = self.DeclareAbstractInputPort(
            "world_state", Value(WorldState()))
        self._index = self.DeclareAbstractState(Value(ArmControllerState()))
        self.DeclareStateOutputPort("controller_state", self._index)
        state_ticket = {self.abstract_state_ticket(self._index),
                        self.time_ticket()}
        self.DeclareVectorOutputPort("q", BasicVector(7), self._CalcQ,
                                     prerequisites_of_calc=state_ticket)
        self.DeclareVectorOutputPort(
            "palm_position", BasicVector(3), self._CalcPalm,
            prerequisites_of_calc=state_ticket)
        self._grip_index = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("grip", self._grip_index)
        self._log_index = DeclareLogRecords(self)
        self.DeclareAbstractOutputPort(
            "status", lambda: Value(ArmStatus()), self._CalcStatus,
            prerequisites_of_calc={self.abstract_state_ticket(self._index)})
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={self.abstract_state_ticket(self._index)})

    def controller_state(self, context) -> ArmControllerState:
        return context.get_abstract_state(self._index).get_value()

    def palm_position(self, q_arm) -> np.ndarray:
        return palm_position(self._side, q_arm)

    def _palm_at_goal(self, current) -> np.ndarray:
        """The palm where the option under way leaves it (the last answer
        is kept, keyed by the never-changed ``q_goal`` array itself)."""
        q_goal, palm = self._last_palm_at_goal
        if current.q_goal is not q_goal:
            palm = frozen_array(self.palm_position(current.q_goal))
            self._last_palm_at_goal = (current.q_goal, palm)
        return palm

    def _CalcQ(self, context, output):
        output.SetFromVector(
            self.controller_state(context).q_at(context.get_time()))

    def _CalcPalm(self, context, output):
        q = self.controller_state(context).q_at(context.get_time())
        output.SetFromVector(self.palm_position(q))

    def _CalcStatus(self, context, output):
        output.set_value(self.controller_state(context).status())

    def _CalcNextUpdateTime(self, context, output):
        current = self.controller_state(context)
        output.SetAtIndex(0, current.t_end if current.phase == MOVING
                          else np.inf)

    def _Update(self, context, state):
        time = context.get_time()
        before = current = self.controller_state(context)
        log = UpdateRecords()
        if current.phase == MOVING:
            if time >= current.t_end:
                current = self._end_motion(current, context, time, log)
            else:
                current = self._retarget(current, context, time, log)
        elif current.phase == AWAITING_WORLD:
            world = self._world.Eval(context)
            if world.grip_seen[self._arm] == current.grip:
                current = self._end_hand_option(current, world, time, log)
        if current.phase == IDLE and before.phase == IDLE:
            current = self._start_next(current, context, time, log)
        if current is not before:
            state.get_mutable_abstract_state(self._index).set_value(current)
            state.get_mutable_discrete_state(self._grip_index).SetAtIndex(
                0, current.grip)
        log.publish(context, state, self._log_index)

    def _start_next(self, current, context, time, log):
        """Starts the commanded option. The command answers the state in
        the Context, so an arm that has just become idle starts in the next
        round; an idle arm takes a new wait only on new estimates."""
        command = self._command.Eval(context)
        if command.option is None:
            if current.option == WAITING and \
                    command.estimate_version == current.beliefs_version:
                return current
            return dc.replace(current, option=WAITING,
                              beliefs_version=command.estimate_version)
        option, target_id = Option(command.option), command.target_id
        q_now = current.q_at(time)
        palm_now = self.palm_position(q_now)
        arms = self._config
        rng = stream_rng(self._seed, f"{self._side}_arm", current.option_count)
        duration = execution.draw_duration(
            arms.option_mean_durations[option], arms.duration_spread, rng)
        moves = option != Option.RELEASE_OBJECT
        error = execution.draw_reach_error(
            arms.reach_error_std if moves else 0.0, rng)
        goal = self._goal(option, command.target_position, palm_now)
        solution = self._ik.solve(goal + error, q_now) if moves else None
        q_goal = solution.q_arm if moves else q_now
        reached = (not moves) or bool(solution.success)
        log.record(time, "option_start", arm=self._side,
                   option=OPTION_NAMES[option], target=target_id, goal=goal,
                   duration=duration, **dict(command.record))
        return dc.replace(
            current, phase=MOVING, option=int(option), target_id=target_id,
            t_start=time, t_end=time + duration, q_start=frozen_array(q_now),
            q_goal=frozen_array(q_goal), goal=frozen_array(goal),
            reach_error=frozen_array(error), reached=bool(reached),
            option_count=current.option_count + 1,
            beliefs_version=command.estimate_version)

    def _goal(self, option, position, palm_now):
        """The palm goal of ``option`` for its target's estimated centre
        ``position``; ``palm_now`` is used only by the untargeted
        releaseObject (None will do for the ``TARGETED_OPTIONS``)."""
        return execution.palm_goal(option, position, palm_now, self._side,
                                   self._geometry)

    def _retarget(self, current, context, time, log):
        """Re-plans the rest of a targeted move whose target's estimate has
        moved by more than the re-target distance."""
        command = self._command.Eval(context)
        if (command.estimate_version == current.beliefs_version
                or current.option not in execution.TARGETED_OPTIONS
                or command.target_position is None):
            return current
        goal = self._goal(current.option, command.target_position, None)
        if np.linalg.norm(goal - current.goal) <= \
                self._config.retarget_distance:
            return dc.replace(current,
                              beliefs_version=command.estimate_version)
        q_now = current.q_at(time)
        solution = self._ik.solve(goal + current.reach_error, q_now)
        reached = bool(solution.success)
        log.record(time, "retarget", arm=self._side,
                   target=current.target_id, goal=goal)
        return dc.replace(
            current, t_start=time, q_start=frozen_array(q_now),
            q_goal=frozen_array(solution.q_arm), goal=frozen_array(goal),
            reached=bool(reached), beliefs_version=command.estimate_version)

    def _end_motion(self, current, context, time, log):
        option = Option(current.option)
        if option == Option.GRASP_OBJECT:
            return dc.replace(current, phase=AWAITING_WORLD, grip=1)
        if option == Option.RELEASE_OBJECT:
            return dc.replace(current, phase=AWAITING_WORLD, grip=0)
        success = current.reached and self._on_target(current, context)
        state = execution.state_after_move(
            option, current.arm_state(TableStatus.OBJECTS_ON_TABLE), success)
        if current.reached and not success and option != Option.MOVE_TO_TABLE:
            current = dc.replace(current, last_miss=self._miss(current))
        return self._finish(current, state, success, time, log)

    def _miss(self, current) -> MissedReach:
        """The ``MissedReach`` of the move under way, which reached its goal
        and found no target there."""
        option = Option(current.option)
        centre, half_width, square = execution.missed_region(
            option, self._palm_at_goal(current), self._side, self._sensitivity, self._geometry)
        return MissedReach(current.last_miss.count + 1, current.target_id, frozen_array(centre),
                           half_width, square)

    def _on_target(self, current, context) -> bool:
        """Whether the palm, where the move left it, is on the move's true
        target (``option_execution.reach_outcome``)."""
        option, target = Option(current.option), current.target_id
        truth = None
        if option == Option.MOVE_TO_OBJECT:
            world = self._world.Eval(context)
            slot = self._object_slots.get(target, -1)
            if slot >= 0 and world.status[slot] == ObjectStatus.ON_TABLE:
                truth = world.positions[slot][:2]
        elif option == Option.MOVE_TO_CONTAINER:
            truth = self._container_xy.get(target)
        palm = self._palm_at_goal(current)
        return execution.reach_outcome(option, palm, current.goal, truth,
                                       self._side, self._sensitivity,
                                       self._geometry)

    def _entity_in_hand(self, world) -> int:
        """The entity the World's magnet put in this hand (-1: none). The
        magnet takes the object nearest the palm, which on a crowded table
        can be a neighbour of the target: the memory must follow the object
        really held, or it would remove the target on placement and keep the
        placed object on the table for good."""
        slot = int(world.holding[self._arm])
        if slot < 0:
            return -1
        return next(entity for entity, entity_slot in
                    self._object_slots.items() if entity_slot == slot)

    def _end_hand_option(self, current, world, time, log):
        if current.option == Option.GRASP_OBJECT:
            held_id = self._entity_in_hand(world)
            held = held_id >= 0
            state = execution.state_after_grasp(
                current.arm_state(TableStatus.OBJECTS_ON_TABLE), held)
            return self._finish(dc.replace(
                current, grip=int(held), held_id=held_id), state, held, time,
                log)
        state = execution.state_after_release(
            current.arm_state(TableStatus.OBJECTS_ON_TABLE))
        return self._finish(dc.replace(current, held_id=-1), state, True,
                            time, log)

    def _finish(self, current, state: ArmState, success, time, log):
        log.record(time, "option_end", arm=self._side,
                   option=OPTION_NAMES[current.option],
                   target=current.target_id, success=bool(success),
                   arm_position=state.arm_position.name,
                   hand_status=state.hand_status.name)
        return dc.replace(
            current, phase=IDLE, arm_position=state.arm_position,
            hand_status=state.hand_status,
            failure_count=current.failure_count + (not success))
