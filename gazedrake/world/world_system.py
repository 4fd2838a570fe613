"""The World system: the ground truth of the task as a Drake LeafSystem.

A thin adapter around ``world.task``: on each event (see
``gazedrake.event_clock``) it spawns on schedule, and acts on each arm's grip
command once (closing grasps, opening releases); its state is a
``WorldState``.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem

from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import WorldState
from gazedrake.random_streams import stream_rng
from gazedrake.task_model import OBJECT_ENTITY_START, SIDES, ObjectStatus
from gazedrake.world import task
from gazedrake.world.scene import PARKED_POSITION


def _entity(slot: int) -> int:
    """The entity id of a pool slot (-1 for none), as the log names it."""
    return OBJECT_ENTITY_START + slot if slot >= 0 else -1


class World(LeafSystem):
    """Ground truth: where the objects are and what the hands hold.

    .. pydrake_system::

        name: World
        input_ports:
        - right_grip
        - left_grip
        - right_palm_position
        - left_palm_position
        output_ports:
        - state
        - object_positions
        - log_records
        - next_update_time

    ``*_grip`` is 1 while an arm's magnet is on; ``*_palm_position`` the
    palm centre in the world frame. ``state`` is the ``WorldState``;
    ``object_positions`` the pool's free-body positions (quaternion, xyz per
    object) for the plant, held objects riding on their palm.
    ``log_records``: the spawns, grasps and releases of the latest update
    that made any (``gazedrake.log_records``).
    ``next_update_time``: the next scheduled spawn.
    """

    def __init__(self, *, rules: task.TaskRules, pool_size: int,
                 initial_objects: int):
        super().__init__()
        self._rules = rules
        self._initial_objects = initial_objects
        self._grip = [self.DeclareVectorInputPort(f"{side}_grip", 1)
                      for side in SIDES]
        self._palm = [self.DeclareVectorInputPort(
            f"{side}_palm_position", 3) for side in SIDES]
        self._state_index = self.DeclareAbstractState(
            Value(task.initial_world(pool_size, rules)))
        self.DeclareStateOutputPort("state", self._state_index)
        self.DeclareVectorOutputPort(
            "object_positions", BasicVector(7 * pool_size),
            self._CalcObjectPositions,
            prerequisites_of_calc={
                self.abstract_state_ticket(self._state_index),
                *[p.ticket() for p in self._palm]})
        self._log_index = DeclareLogRecords(self)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Initialize)
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={ self.abstract_state_ticket(self._state_index)})

    def world_state(self, context) -> WorldState:
        return context.get_abstract_state(self._state_index).get_value()

    def _Initialize(self, context, state):
        world, log = self.world_state(context), UpdateRecords()
        for _ in range(self._initial_objects):
            world = self._spawn(world, context.get_time(), "initial", log)
        state.get_mutable_abstract_state(self._state_index).set_value(world)
        log.publish(context, state, self._log_index)

    def _spawn(self, world, time, reason, log):
        rng = stream_rng(self._rules.seed, "spawn", world.spawn_count)
        world, slot, cause = task.spawn(world, self._rules, rng)
        if slot < 0:
            log.record(time, "spawn_skipped", reason=reason, cause=cause)
            return world.replace(skipped_count=world.skipped_count + 1)
        log.record(time, "spawn", entity=_entity(slot), reason=reason,
                   side=SIDES[world.side[slot]],
                   position=world.positions[slot])
        return world

    def _CalcNextUpdateTime(self, context, output):
        output.SetAtIndex(0, self.world_state(context).next_spawn_time)

    def _Update(self, context, state):
        time = context.get_time()
        world = before = self.world_state(context)
        log = UpdateRecords()
        if time >= world.next_spawn_time:
            world = self._spawn(world, time, "schedule", log)
            world = world.replace(next_spawn_time=world.next_spawn_time
                                  + self._rules.spawn_period)
        for arm in range(2):
            grip = int(self._grip[arm].Eval(context)[0] > 0.5)
            if grip != world.grip_seen[arm]:
                world = self._act_on_grip(context, world, arm, grip, log)
        if world is not before:
            state.get_mutable_abstract_state(self._state_index).set_value(
                world)
        log.publish(context, state, self._log_index)

    def _act_on_grip(self, context, world, arm, grip, log):
        time = context.get_time()
        palm = self._palm[arm].Eval(context)
        grip_seen = world.grip_seen.copy()
        grip_seen[arm] = grip
        world = world.replace(grip_seen=grip_seen)
        if grip:
            world, slot = task.grasp(world, self._rules, arm, palm)
            log.record(time, "grasp", arm=SIDES[arm], entity=_entity(slot),
                       success=slot >= 0, palm=palm)
            if slot < 0:
                world = world.replace(
                    failed_grasp_count=world.failed_grasp_count + 1)
            return world
        world, slot, outcome = task.release(world, self._rules, arm, palm)
        if outcome is not None:
            log.record(time, "release", arm=SIDES[arm], entity=_entity(slot),
                       outcome=outcome, palm=palm)
        if outcome == "placed":
            world = self._spawn(world, time, "placement", log)
        return world

    def _CalcObjectPositions(self, context, output):
        world = self.world_state(context)
        in_play = np.isin(world.status, (ObjectStatus.ON_TABLE,
                                         ObjectStatus.IN_HAND))
        positions = np.where(in_play[:, None], world.positions,
                             PARKED_POSITION)
        for arm in range(2):
            slot = world.holding[arm]
            if slot >= 0:
                positions[slot] = self._palm[arm].Eval(context) - [
                    0.0, 0.0, self._rules.grasp_height]
        q = np.zeros((len(positions), 7))
        q[:, 0] = 1.0
        q[:, 4:] = positions
        output.SetFromVector(q.ravel())
