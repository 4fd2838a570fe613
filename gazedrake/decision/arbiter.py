"""GazeArbiter: decides where the one pair of eyes looks next.

Whenever the eyes are free (the gaze has settled and the beliefs include
the image of the last fixation) the arbiter asks its strategy for the next
fixation point. The command goes out only after the decision time has passed on the
simulator clock: ``measured`` charges the wall-clock time of the strategy's
own computation (as the paper's robot paid for its 0.5 s decisions),
``fixed`` a set number of seconds, ``zero`` nothing, ``paper`` what the
paper reports (section III): ``paper_decision_time`` (0.5 s) for a strategy
that deliberates (weighs imagined observations: reward and its variants),
nothing for the baselines, which "make a decision almost instantly". With
``fixed``, ``zero`` or ``paper`` a trial is a pure function of its seed.
"""

import dataclasses as dc
import time as wall_clock

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.decision import decision_time
from gazedrake.decision.decision_inputs import DecisionInputs
from gazedrake.decision.decision_time import DECISION_TIME_MODES
from gazedrake.decision.strategies import strategy_entry
from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.immutable import Immutable, frozen_array
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import ArmOutlook, FixationCommand, GazeState
from gazedrake.perception.detection.field_of_view import in_field_of_view
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.robot import gaze_geometry
from gazedrake.task_model import OBJECT_ENTITY_START, SIDES

FIXATION_TARGETS = ("container", "object", "search point")
"""What a decided fixation is for, as the summary counts them."""


def fixation_time(config) -> float:
    """A strategy's own fixed fixation duration: the ``ArbiterConfig``
    field ``config``'s strategy's entry names (Sprague and Ballard's for
    theirs), nothing for the others. It is that strategy's deterministic
    decision time, charged under "paper" as the paper's 0.5 s is charged
    to the strategies that deliberate (``paper_charge``)."""
    field = strategy_entry(config.strategy).fixation_time_field
    return float(getattr(config, field)) if field else 0.0


def paper_charge(config, deliberates: bool) -> float:
    """What a decision of ``config``'s strategy costs under the "paper"
    mode: the paper's ``paper_decision_time`` if the strategy deliberates,
    or its own fixed fixation duration (``fixation_time``) if longer;
    nothing for the baselines. The other modes charge every strategy
    alike, so that no comparison under "zero", "measured" or "fixed" is
    confounded by one strategy's dwell."""
    return max(config.paper_decision_time if deliberates else 0.0, fixation_time(config))


def fixation_target(entity_id: int) -> str:
    """The kind of target of a fixation for ``entity_id`` (-1: a search
    point)."""
    if entity_id < 0:
        return "search point"
    return "container" if entity_id < OBJECT_ENTITY_START else "object"


@dc.dataclass(frozen=True)
class ArbiterState(Immutable):
    command: FixationCommand = FixationCommand()
    pending: FixationCommand | None = None
    release_time: float = 0.0
    decision_count: int = 0
    cell_spawns_seen: tuple = ()
    """For each spawn cell (the sides' cells in ``SIDES`` order), how many
    objects the robot expected to have appeared when the cell's centre was
    last inside the camera's view (0: never)."""

    target_counts: tuple = (0,) * len(FIXATION_TARGETS)
    """Decisions so far per kind of target (``FIXATION_TARGETS``)."""

    last_visited: int = -1
    """The loop key (``GazeChoice.loop_key``) of the last decided fixation,
    -1 before the first: where round robin's loop continues."""

    def fixation_targets(self) -> dict:
        """Decisions per kind of target, the kinds that occurred."""
        return {kind: count for kind, count in
                zip(FIXATION_TARGETS, self.target_counts) if count}


class GazeArbiter(LeafSystem):
    """Chooses fixations with a named strategy.

    .. pydrake_system::

        name: GazeArbiter
        input_ports:
        - beliefs
        - right_arm_outlook
        - left_arm_outlook
        - gaze_state
        output_ports:
        - fixation_command
        - log_records
        - next_update_time

    ``log_records``: the latest ``decision`` (``gazedrake.log_records``).
    ``next_update_time``: when a decided command is released, else when the
    commanded gaze settles (the eyes may be free from then on).
    """

    def __init__(self, *, strategy, config, camera, task, spawn_cells,
                 object_radius):
        """``config`` is the Scenario's ``ArbiterConfig`` (the decision-time
        mode and its seconds; its strategy's entry says whether a look
        holds the eyes a least time), ``camera`` its ``CameraConfig`` (the
        view), ``task`` its ``TaskConfig`` (the objects at the start and
        the spawn period, by which the arbiter expects new objects).
        ``strategy`` decides (``decide(DecisionInputs)``, ``deliberates``).
        ``spawn_cells`` maps each side to the centres (K, 3) of the equal
        cells that tile its spawn region, where new objects appear; the
        arbiter keeps, for each cell, how many objects had appeared (as far
        as the robot can know) when it was last seen: when an object of
        ``object_radius`` at its centre was wholly inside the camera's view
        (``field_of_view.in_field_of_view``), as the triangulation needs an
        object clear of the image border. A look marks searched only the
        cells it saw, so a view of part of a region leaves the rest stale.
        A strategy with a fixed fixation duration (Sprague and Ballard's)
        is charged it under "paper" only (``paper_charge``)."""
        super().__init__()
        self._initial_objects = task.initial_objects
        self._spawn_period = task.spawn_period
        cell_sides = np.array([side for side in SIDES for _ in spawn_cells[side]])
        self._cells_of_side = {side: cell_sides == side for side in SIDES}
        self._cells = np.vstack([np.asarray(spawn_cells[side], float).reshape(-1, 3) for side in SIDES])
        self._fov = (camera.focal.y, camera.width / camera.height, object_radius)
        if config.decision_time not in DECISION_TIME_MODES:
            raise ValueError(f"unknown decision time {config.decision_time}")
        self._strategy = strategy
        self._mode = config.decision_time
        self._fixed = config.fixed_decision_time
        self._paper = paper_charge(config, strategy.deliberates)
        self._beliefs = self.DeclareAbstractInputPort(
            "beliefs", Value(BeliefSet()))
        self._arms = {side: self.DeclareAbstractInputPort(
            f"{side}_arm_outlook", Value(ArmOutlook()))
            for side in SIDES}
        self._gaze = self.DeclareAbstractInputPort("gaze_state",
                                                   Value(GazeState()))
        self._index = self.DeclareAbstractState(Value(ArbiterState(
            cell_spawns_seen=(0.0,) * len(self._cells))))
        self._command_index = self.DeclareAbstractState(
            Value(FixationCommand()))
        self.DeclareStateOutputPort("fixation_command", self._command_index)
        self._log_index = DeclareLogRecords(self)
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={self.abstract_state_ticket(self._index), self._gaze.ticket()})

    def arbiter_state(self, context) -> ArbiterState:
        return context.get_abstract_state(self._index).get_value()

    def _eyes_free(self, context, arbiter: ArbiterState) -> bool:
        gaze = self._gaze.Eval(context)
        return (arbiter.pending is None
                and gaze.fixation_id == arbiter.command.command_id
                and gaze.settled(context.get_time())
                and self._beliefs.Eval(context).fixation_id
                == gaze.fixation_id)

    def _CalcNextUpdateTime(self, context, output):
        arbiter = self.arbiter_state(context)
        output.SetAtIndex(0, self._gaze.Eval(context).settle_time
                          if arbiter.pending is None
                          else arbiter.release_time)

    def _Update(self, context, state):
        time = context.get_time()
        arbiter = self.arbiter_state(context)
        if arbiter.pending is not None and time >= arbiter.release_time:
            arbiter = dc.replace(arbiter, command=arbiter.pending,
                                 pending=None)
        elif self._eyes_free(context, arbiter):
            log = UpdateRecords()
            arbiter = self._decide(context, arbiter, time, log)
            log.publish(context, state, self._log_index)
        else:
            return
        state.get_mutable_abstract_state(self._index).set_value(arbiter)
        state.get_mutable_abstract_state(self._command_index).set_value(
            arbiter.command)

    def expected_spawns(self, time, placements) -> float:
        """Objects that have appeared by ``time`` under the task's rule."""
        return float(self._initial_objects
                     + np.floor(time / self._spawn_period) + placements)

    def _searched(self, arbiter, gaze, eye, spawns) -> tuple:
        """Spawn-cell sightings after the fixation just read."""
        seen = in_field_of_view(eye, gaze.point, self._cells, *self._fov)
        return tuple(np.where(seen, spawns, arbiter.cell_spawns_seen))

    def _unseen_by_side(self, arbiter, spawns) -> dict:
        """Side -> (K,) objects expected since each cell was last seen."""
        unseen = spawns - np.array(arbiter.cell_spawns_seen)
        return {side: unseen[cells] for side, cells in self._cells_of_side.items()}

    def _decide(self, context, arbiter, time, log) -> ArbiterState:
        gaze = self._gaze.Eval(context)
        eye = gaze_geometry.eye_pose_world(gaze.q_goal)[:3, 3]
        beliefs = self._beliefs.Eval(context)
        spawns = self.expected_spawns(time, beliefs.placements)
        arbiter = dc.replace(arbiter, cell_spawns_seen=self._searched(
            arbiter, gaze, eye, spawns))
        inputs = DecisionInputs(
            time, arbiter.decision_count, beliefs,
            {side: port.Eval(context) for side, port in self._arms.items()},
            gaze, eye, self._unseen_by_side(arbiter, spawns),
            arbiter.last_visited)
        start = wall_clock.perf_counter()
        decision = self._strategy.decide(inputs)
        elapsed = wall_clock.perf_counter() - start
        charged = {decision_time.MEASURED: elapsed, decision_time.FIXED: self._fixed,
                   decision_time.ZERO: 0.0, decision_time.PAPER: self._paper}[self._mode]
        log.record(time, "decision", point=decision.point,
                   entity=decision.entity_id, values=decision.values,
                   decision_time=charged)
        command = FixationCommand(arbiter.command.command_id + 1,
                                  frozen_array(decision.point))
        counts = list(arbiter.target_counts)
        counts[FIXATION_TARGETS.index(fixation_target(decision.entity_id))] \
            += 1
        arbiter = dc.replace(arbiter, decision_count=arbiter.decision_count
                             + 1, target_counts=tuple(counts),
                             last_visited=decision.loop_key)
        if charged == 0.0:
            return dc.replace(arbiter, command=command)
        return dc.replace(arbiter, pending=command,
                          release_time=time + charged)
