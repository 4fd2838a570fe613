"""VisualMemorySystem: the particle-filter visual memory as a LeafSystem.

A thin adapter around ``particle_filter.VisualMemory``. Its state is an
immutable ``MemoryState``; each event (the observations of a fixation, a
grasp or release by an arm, a due unseen-diffusion) rebuilds the memory from
the snapshot, applies the event with a random stream keyed by the event, and
stores the new snapshot. The memory learns about grasps and releases from
the arms (proprioception), never from the ground truth: a grasped object's
belief is the palm, an object released over its container (the arm on its
container) leaves the memory (and counts as placed), one released elsewhere
is where the palm let it go. Every sighting counts: an object the robot
believed placed but that is still on the table (a release beside the
container) comes back into memory when it is seen.
"""

import dataclasses as dc

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.immutable import Immutable
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import ArmStatus
from gazedrake.perception.estimation.triangulator_system import ObservationSet
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.perception.memory.particle_filter import VisualMemory
from gazedrake.random_streams import stream_rng
from gazedrake.task_model import SIDES, ArmPosition, HandStatus

DIFFUSION_COUNTER_OFFSET = 10**9
HAND_COUNTER_OFFSET = 2 * 10**9
MISS_COUNTER_OFFSET = 3 * 10**9
"""Diffusion, hand and missed-reach events draw from the memory stream
above these counters, apart from the per-fixation draws (counter =
fixation id)."""


@dc.dataclass(frozen=True)
class MemoryState(Immutable):
    beliefs: BeliefSet = BeliefSet()
    holding: tuple = (-1, -1)
    """Object each arm (right, left) holds, as the memory knows it."""

    placed_count: int = 0
    """Releases over the arm's own container: what the robot believes it
    has placed."""

    next_diffusion: float = np.inf
    diffusion_count: int = 0
    misses_used: tuple = (0, 0)
    """Each arm's (right, left) ``MissedReach.count`` last used."""


class VisualMemorySystem(LeafSystem):
    """One particle filter per entity seen, updated at every fixation.

    .. pydrake_system::

        name: VisualMemorySystem
        input_ports:
        - observations
        - right_arm_status
        - left_arm_status
        - right_palm_position
        - left_palm_position
        output_ports:
        - beliefs
        - log_records
        - next_update_time

    ``log_records``: the latest fixation's ``observation`` and each
    missed reach used (``miss``, ``gazedrake.log_records``). ``next_update_time``: when the next
    unseen-diffusion is due.
    """

    def __init__(self, *, perception, seed: int, model, kinds: dict):
        """``perception`` is the Scenario's ``PerceptionConfig`` (particles
        per entity, the unseen-diffusion rule), ``seed`` the trial's,
        ``model`` the ``ObservationModel``, ``kinds`` entity id ->
        "object" or "container"."""
        super().__init__()
        self._perception = perception
        self._seed = seed
        self._model = model
        self._kinds = kinds
        self._observations = self.DeclareAbstractInputPort(
            "observations", Value(ObservationSet()))
        self._arms = [self.DeclareAbstractInputPort(
            f"{side}_arm_status", Value(ArmStatus()))
            for side in SIDES]
        self._palms = [self.DeclareVectorInputPort(
            f"{side}_palm_position", 3) for side in SIDES]
        self._index = self.DeclareAbstractState(Value(MemoryState()))
        self._beliefs_index = self.DeclareAbstractState(Value(BeliefSet()))
        self.DeclareStateOutputPort("beliefs", self._beliefs_index)
        self._log_index = DeclareLogRecords(self)
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={self.abstract_state_ticket(self._index)})

    def memory_state(self, context) -> MemoryState:
        return context.get_abstract_state(self._index).get_value()

    def _memory(self, state: MemoryState, time, counter) -> VisualMemory:
        perception = self._perception
        return VisualMemory.restored(
            self._model, perception.n_particles,
            rng=stream_rng(self._seed, "memory", counter),
            beliefs=state.beliefs.entities, time=time,
            diffusion_std=perception.diffusion_std,
            unseen_interval=perception.unseen_interval)

    def _CalcNextUpdateTime(self, context, output):
        output.SetAtIndex(0, self.memory_state(context).next_diffusion)

    def _Update(self, context, state):
        time = context.get_time()
        before = current = self.memory_state(context)
        log = UpdateRecords()
        observations = self._observations.Eval(context)
        if observations.fixation_id > current.beliefs.fixation_id:
            current = self._observe(current, observations, log)
        for arm in range(len(SIDES)):
            current = self._follow_hand(context, current, arm, time)
            current = self._learn_from_miss(context, current, arm, time, log)
        if time >= current.next_diffusion:
            current = self._diffuse(current, time)
        if current is not before:
            state.get_mutable_abstract_state(self._index).set_value(current)
            state.get_mutable_abstract_state(self._beliefs_index).set_value(
                current.beliefs)
        log.publish(context, state, self._log_index)

    def _snapshot(self, current, memory, fixation_id=None, **changes):
        beliefs = BeliefSet(
            tuple(memory.beliefs()), current.beliefs.version + 1,
            current.beliefs.fixation_id if fixation_id is None
            else fixation_id, changes.get("placed_count",
                                          current.placed_count))
        return dc.replace(current, beliefs=beliefs,
                          next_diffusion=memory.next_diffusion_time(),
                          **changes)

    def _observe(self, current, observations: ObservationSet, log):
        memory = self._memory(current, observations.time,
                              observations.fixation_id)
        detections = [
            (e.entity_id, self._kinds[e.entity_id],
             np.asarray(e.estimate_xy), e.height)
            for e in observations.estimates
            if np.all(np.isfinite(e.estimate_xy))]
        memory.observe(observations.time, observations.point, detections)
        log.record(observations.time, "observation",
                   fixation=observations.fixation_id,
                   estimates={int(d[0]): d[2] for d in detections})
        return self._snapshot(current, memory, observations.fixation_id)

    def _follow_hand(self, context, current, arm, time):
        status = self._arms[arm].Eval(context)
        held = current.holding[arm]
        grasping = status.hand_status == HandStatus.GRASPING
        if grasping == (held >= 0):
            return current
        palm = self._palms[arm].Eval(context)[:2]
        memory = self._memory(current, time, HAND_COUNTER_OFFSET
                              + current.beliefs.version)
        holding = list(current.holding)
        placed = current.placed_count
        if grasping:
            held = status.held_id
            if held in memory:
                memory.hold(held, palm, time)
            holding[arm] = held
        else:
            if held in memory and status.arm_position == \
                    ArmPosition.ON_CONTAINER:
                memory.remove(held)
                placed += 1
            elif held in memory:
                memory.release(held, palm, time)
            holding[arm] = -1
        return self._snapshot(current, memory, holding=tuple(holding),
                              placed_count=placed)

    def _learn_from_miss(self, context, current, arm, time, log):
        """A new missed reach of ``arm`` (``messages.MissedReach``) used as
        evidence that its target is not where the reach went
        (``VisualMemory.exclude``), once."""
        miss = self._arms[arm].Eval(context).last_miss
        if miss.count <= current.misses_used[arm]:
            return current
        used = list(current.misses_used)
        used[arm] = miss.count
        if current.beliefs.get(miss.target_id) is None:
            return dc.replace(current, misses_used=tuple(used))
        memory = self._memory(current, time, MISS_COUNTER_OFFSET + current.beliefs.version)
        memory.exclude(miss.target_id, miss.centre, miss.half_width, miss.square, time)
        log.record(time, "miss", arm=SIDES[arm], target=miss.target_id, centre=miss.centre)
        return self._snapshot(current, memory, misses_used=tuple(used))

    def _diffuse(self, current, time):
        memory = self._memory(current, time, DIFFUSION_COUNTER_OFFSET
                              + current.diffusion_count)
        memory.advance_to(time)
        return self._snapshot(current, memory,
                              diffusion_count=current.diffusion_count + 1)
