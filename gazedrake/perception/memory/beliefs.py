"""What the robot believes about where things are: one snapshot format.

The visual memory (particle filters) and the oracle (ground truth) both
publish a ``BeliefSet`` of ``EntityBelief``s, so the arm controllers and the
gaze arbiter read the same thing whatever the perception mode. Snapshots are
immutable: an observation makes a new snapshot with a higher ``version``.
"""

import dataclasses as dc

from gazedrake.immutable import Immutable, frozen_array
from gazedrake.perception.memory.particle_filter import EntityBelief


def exact_belief(entity_id, kind, position, time, held=False) -> EntityBelief:
    """A certain belief: one particle at the true position."""
    return EntityBelief(int(entity_id), kind, float(position[2]),
                        frozen_array([position[:2]]), frozen_array([1.0]),
                        float(time), float(time), held)


@dc.dataclass(frozen=True)
class BeliefSet(Immutable):
    """Beliefs about every entity in memory, sorted by id. Copying a
    snapshot shares it (and its beliefs), which are never changed."""

    entities: tuple = ()
    version: int = 0
    fixation_id: int = 0
    """The last fixation whose observations these beliefs include."""

    placements: int = 0
    """Objects the robot has put in its containers so far."""

    def get(self, entity_id: int) -> EntityBelief | None:
        for entity in self.entities:
            if entity.entity_id == entity_id:
                return entity
        return None

    def of_kind(self, kind: str) -> list[EntityBelief]:
        return [e for e in self.entities if e.kind == kind]
