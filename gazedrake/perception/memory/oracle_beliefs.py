"""The oracle perception mode: beliefs that are the ground truth.

Serves the scripted policy before perception exists, and the ``oracle``
upper bound of the experiments, where gaze cannot matter.
"""

from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.messages import WorldState
from gazedrake.perception.detection.fixation_reader import DetectionSet
from gazedrake.perception.memory.beliefs import BeliefSet, exact_belief
from gazedrake.task_model import ObjectStatus


class OracleBeliefs(LeafSystem):
    """Publishes the true positions of the containers and of the objects on
    the table or in a hand as certain beliefs.

    .. pydrake_system::

        name: OracleBeliefs
        input_ports:
        - world_state
        - detections
        output_ports:
        - beliefs

    ``detections`` only tells which fixation the beliefs are current for.
    """

    def __init__(self, *, scene):
        super().__init__()
        self._containers = [
            (e.entity_id, scene.container_positions[e.side])
            for e in scene.containers.values()]
        self._object_ids = [e.entity_id for e in scene.objects]
        self._world = self.DeclareAbstractInputPort(
            "world_state", Value(WorldState()))
        self._detections = self.DeclareAbstractInputPort(
            "detections", Value(DetectionSet()))
        self._memo = (None, None, BeliefSet())
        """The last world snapshot, fixation id and their beliefs: Drake
        recomputes this output after every tick, the answer changes only
        with them."""
        self.DeclareAbstractOutputPort(
            "beliefs", lambda: Value(BeliefSet()), self._CalcBeliefs,
            prerequisites_of_calc={self._world.ticket(),
                                   self._detections.ticket()})

    def _CalcBeliefs(self, context, output):
        world = self._world.Eval(context)
        fixation_id = self._detections.Eval(context).fixation_id
        if world is not self._memo[0] or fixation_id != self._memo[1]:
            self._memo = (world, fixation_id,
                          self._beliefs(world, fixation_id))
        output.set_value(self._memo[2])

    def _beliefs(self, world, fixation_id) -> BeliefSet:
        seen = 0.0  # the truth is always current
        entities = [exact_belief(i, "container", p, seen)
                    for i, p in self._containers]
        on_table, in_hand = int(ObjectStatus.ON_TABLE), int(
            ObjectStatus.IN_HAND)
        for slot, status in enumerate(world.status.tolist()):
            if status in (on_table, in_hand):
                entities.append(exact_belief(
                    self._object_ids[slot], "object", world.positions[slot],
                    seen, held=status == in_hand))
        return BeliefSet(tuple(entities), world.version, fixation_id,
                         world.placed_count)
